/* Kestrel as a Crazyflie out-of-tree controller (docs/c-api.md, "Crazyflie").
 *
 * - controllerOutOfTree() runs at 1 kHz in the stabilizer task: one inner tick.
 * - kcf_mpc_step() runs every T_s = 20 ms in a FreeRTOS task of lower priority than the
 *   stabilizer: one outer tick on the latest state and setpoint.
 * - The two exchange a KestrelSetpoint (MPC -> attitude loop) and the state and
 *   reference (stabilizer -> MPC), each copied inside a short critical section.
 *
 * The host C test compiles and runs this file with guides/crazyflie_types.h standing in
 * for the firmware headers. */
#include <math.h>
#include <stdbool.h>
#include <string.h>

#include "crazyflie_types.h"
#include "kestrel.h"

#define KCF_DEG_TO_RAD 0.017453292519943295f

static _Alignas(KESTREL_CONTROLLER_ALIGN) uint8_t kcf_storage[KESTREL_CONTROLLER_SIZE];
static KestrelController *kcf_controller;
static bool kcf_ready;
static float kcf_inner_period, kcf_outer_period;

/* Shared between the stabilizer (writer of state/reference, reader of the setpoint) and
 * the MPC task (the other way round). */
static KestrelState kcf_shared_state;
static KestrelReference kcf_shared_reference;
static KestrelSetpoint kcf_shared_setpoint;
static uint32_t kcf_setpoint_step; /* stabilizer step of the last outer tick */
static uint32_t kcf_step_now;

/* Crazyflie state -> Kestrel state. state->attitude is in degrees with the legacy pitch
 * sign (positive pitch = nose down); the gyro is in deg/s, body x forward, y left, z up. */
void kcf_state(const state_t *state, const sensorData_t *sensors, KestrelState *out) {
    out->position[0] = state->position.x;
    out->position[1] = state->position.y;
    out->position[2] = state->position.z;
    out->velocity[0] = state->velocity.x;
    out->velocity[1] = state->velocity.y;
    out->velocity[2] = state->velocity.z;
    out->attitude[0] = state->attitude.roll * KCF_DEG_TO_RAD;
    out->attitude[1] = -state->attitude.pitch * KCF_DEG_TO_RAD;
    out->attitude[2] = state->attitude.yaw * KCF_DEG_TO_RAD;
    out->body_rate[0] = sensors->gyro.x * KCF_DEG_TO_RAD;
    out->body_rate[1] = sensors->gyro.y * KCF_DEG_TO_RAD;
    out->body_rate[2] = sensors->gyro.z * KCF_DEG_TO_RAD;
}

/* A single-point setpoint (position, velocity, yaw in degrees) -> the 20-sample preview:
 * sample i is the setpoint moved on at its velocity for (i + 1) T_s. A hover setpoint
 * (zero velocity) gives a hold. */
void kcf_reference(const setpoint_t *sp, float outer_period, KestrelReference *out) {
    const float p[3] = {sp->position.x, sp->position.y, sp->position.z};
    const float v[3] = {sp->velocity.x, sp->velocity.y, sp->velocity.z};
    for (int i = 0; i < KESTREL_HORIZON; i++) {
        const float t = (float)(i + 1) * outer_period;
        for (int a = 0; a < 3; a++) {
            out->position[i][a] = p[a] + v[a] * t;
            out->velocity[i][a] = v[a];
        }
    }
    out->yaw = sp->attitude.yaw * KCF_DEG_TO_RAD;
    out->yaw_rate = 0.0f;
}

/* Kestrel's command -> the force/torque interface of the power distribution: total
 * thrust m g + U_z (N) and body torques (N m). */
void kcf_control(const KestrelInnerOutput *out, control_t *control) {
    control->controlMode = controlModeForceTorque;
    control->thrustSi = out->total_thrust > 0.0f ? out->total_thrust : 0.0f;
    control->torqueX = out->torque[0];
    control->torqueY = out->torque[1];
    control->torqueZ = out->torque[2];
}

/* The vehicle: Crazyflie 2.1 figures, to be replaced by the identified ones; the gains
 * of the paper configuration are for a 1.5 kg vehicle and must be re-tuned. */
static void kcf_settings(KestrelSettings *s) {
    kestrel_settings_default(s);
    s->vehicle.mass = 0.032f;
    s->vehicle.inertia[0] = 1.66e-5f;
    s->vehicle.inertia[1] = 1.67e-5f;
    s->vehicle.inertia[2] = 2.93e-5f;
    s->vehicle.roll_arm = 0.046f;
    s->vehicle.pitch_arm = 0.046f;
    s->vehicle.yaw_torque_ratio = 0.006f;
    s->flatness.min_thrust = 0.1f * s->vehicle.mass * s->vehicle.gravity;
    s->flatness.max_thrust = 1.9f * s->vehicle.mass * s->vehicle.gravity;
    s->mpc.iteration_budget = 12; /* bounds the outer tick on the STM32F405 */
}

void controllerOutOfTreeInit(void) {
    KestrelSettings s;
    kcf_settings(&s);
    kcf_ready = kestrel_controller_init(kcf_storage, sizeof kcf_storage, &kcf_controller) ==
                    KESTREL_STATUS_OK &&
                kestrel_controller_configure(kcf_controller, &s, NULL) == KESTREL_STATUS_OK &&
                kestrel_controller_periods(kcf_controller, &kcf_inner_period,
                                           &kcf_outer_period) == KESTREL_STATUS_OK;
    memset(&kcf_shared_setpoint, 0, sizeof kcf_shared_setpoint);
    kcf_shared_setpoint.total_thrust = s.vehicle.mass * s.vehicle.gravity;
}

bool controllerOutOfTreeTest(void) { return kcf_ready; }

/* 1 kHz, stabilizer task. */
void controllerOutOfTree(control_t *control, const setpoint_t *setpoint,
                         const sensorData_t *sensors, const state_t *state,
                         const stabilizerStep_t stabilizerStep) {
    KestrelState measured;
    kcf_state(state, sensors, &measured);
    KestrelReference reference;
    kcf_reference(setpoint, kcf_outer_period, &reference);
    KestrelSetpoint sp;
    uint32_t sp_step;
    taskENTER_CRITICAL();
    kcf_shared_state = measured;
    kcf_shared_reference = reference;
    kcf_step_now = stabilizerStep;
    sp = kcf_shared_setpoint;
    sp_step = kcf_setpoint_step;
    taskEXIT_CRITICAL();
    const KestrelInnerTiming timing = {
        .dt = kcf_inner_period,
        .measurement_age = 0.0f,
        .setpoint_age = (float)(stabilizerStep - sp_step) * kcf_inner_period,
    };
    KestrelInnerOutput out;
    if (!kcf_ready || setpoint->mode.z == modeDisable ||
        kestrel_inner_tick(kcf_controller, &measured, &sp, &timing, &out) != KESTREL_STATUS_OK) {
        control->controlMode = controlModeForceTorque;
        control->thrustSi = 0.0f;
        control->torqueX = control->torqueY = control->torqueZ = 0.0f;
        return;
    }
    kcf_control(&out, control);
}

/* Every 20 ms in the MPC task, e.g.
 *   for (TickType_t last = xTaskGetTickCount();; vTaskDelayUntil(&last, M2T(20)))
 *       kcf_mpc_step();
 * created with xTaskCreate at a priority below STABILIZER_TASK_PRI. */
void kcf_mpc_step(void) {
    KestrelState measured;
    KestrelReference reference;
    uint32_t step;
    taskENTER_CRITICAL();
    measured = kcf_shared_state;
    reference = kcf_shared_reference;
    step = kcf_step_now;
    taskEXIT_CRITICAL();
    KestrelOuterOutput out;
    if (!kcf_ready ||
        kestrel_outer_tick(kcf_controller, &measured, &reference, 0.0f, &out) !=
            KESTREL_STATUS_OK) {
        return;
    }
    taskENTER_CRITICAL();
    kcf_shared_setpoint = out.setpoint;
    kcf_setpoint_step = step;
    taskEXIT_CRITICAL();
}
