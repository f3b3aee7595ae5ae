/* Runs the integration code of docs/c-api.md (guides/): the Crazyflie out-of-tree
 * controller with its MPC step, and the PX4 conversions. */
#include <math.h>
#include <string.h>

#include "guides/crazyflie_types.h"
#include "guides/px4_types.h"
#include "test_support.h"

void kcf_state(const state_t *state, const sensorData_t *sensors, KestrelState *out);
void kcf_reference(const setpoint_t *sp, float outer_period, KestrelReference *out);
void controllerOutOfTreeInit(void);
bool controllerOutOfTreeTest(void);
void controllerOutOfTree(control_t *control, const setpoint_t *setpoint,
                         const sensorData_t *sensors, const state_t *state,
                         const stabilizerStep_t stabilizerStep);
void kcf_mpc_step(void);
void kpx4_state(const struct vehicle_local_position_s *lp, const struct vehicle_attitude_s *att,
                const struct vehicle_angular_velocity_s *rate, KestrelState *out);
void kpx4_reference(const struct trajectory_setpoint_s *sp, const float hold_enu[3],
                    float outer_period, KestrelReference *out);
void kpx4_setpoints(const KestrelInnerOutput *out, const float max_torque[3], float max_thrust,
                    struct vehicle_torque_setpoint_s *torque,
                    struct vehicle_thrust_setpoint_s *thrust);

static bool near(float a, float b) { return fabsf(a - b) < 1e-5f; }

static void test_crazyflie(void) {
    state_t state;
    memset(&state, 0, sizeof state);
    sensorData_t sensors;
    memset(&sensors, 0, sizeof sensors);
    state.attitude.pitch = 10.0f; /* legacy sign: nose down */
    sensors.gyro.y = 90.0f;
    state.position.z = 0.5f;
    KestrelState k;
    kcf_state(&state, &sensors, &k);
    CHECK(near(k.attitude[1], -10.0f * 0.017453292519943295f));
    CHECK(near(k.body_rate[1], 0.5f * 3.14159265f));
    CHECK(k.position[2] == 0.5f);

    setpoint_t sp;
    memset(&sp, 0, sizeof sp);
    sp.position.x = 1.0f;
    sp.velocity.x = 0.5f;
    sp.attitude.yaw = 90.0f;
    sp.mode.z = modeAbs;
    KestrelReference r;
    kcf_reference(&sp, 0.02f, &r);
    CHECK(near(r.position[0][0], 1.01f) && near(r.position[19][0], 1.2f));
    CHECK(r.velocity[19][0] == 0.5f && near(r.yaw, 1.5707963f));

    controllerOutOfTreeInit();
    CHECK(controllerOutOfTreeTest());
    /* Hover at the setpoint: thrust m g, small torques, force/torque mode. */
    memset(&state, 0, sizeof state);
    memset(&sensors, 0, sizeof sensors);
    memset(&sp, 0, sizeof sp);
    state.position.z = 1.0f;
    sp.position.z = 1.0f;
    sp.mode.z = modeAbs;
    control_t control;
    for (stabilizerStep_t step = 0; step < 100; step++) {
        if (step % 20 == 0) {
            controllerOutOfTree(&control, &sp, &sensors, &state, step);
            kcf_mpc_step();
        }
        controllerOutOfTree(&control, &sp, &sensors, &state, step);
    }
    CHECK(control.controlMode == controlModeForceTorque);
    CHECK(fabsf(control.thrustSi - 0.032f * 9.81f) < 1e-4f);
    CHECK(fabsf(control.torqueX) < 1e-6f && fabsf(control.torqueY) < 1e-6f);
    sp.mode.z = modeDisable;
    controllerOutOfTree(&control, &sp, &sensors, &state, 100);
    CHECK(control.thrustSi == 0.0f);
}

static void test_px4(void) {
    /* Level, heading east (NED yaw +90 deg), 2 m up, moving north at 1 m/s. */
    const float h = 0.70710678f;
    struct vehicle_attitude_s att = {0, {h, 0.0f, 0.0f, h}};
    struct vehicle_local_position_s lp = {0, 3.0f, 4.0f, -2.0f, 1.0f, 0.0f, 0.0f};
    struct vehicle_angular_velocity_s rate = {0, {0.1f, 0.2f, 0.3f}};
    KestrelState k;
    kpx4_state(&lp, &att, &rate, &k);
    CHECK(near(k.position[0], 4.0f) && near(k.position[1], 3.0f) && near(k.position[2], 2.0f));
    CHECK(near(k.velocity[1], 1.0f) && near(k.velocity[0], 0.0f));
    CHECK(near(k.attitude[2], 0.0f)); /* east is yaw 0 in ENU */
    CHECK(near(k.body_rate[0], 0.1f) && near(k.body_rate[1], -0.2f) && near(k.body_rate[2], -0.3f));

    struct trajectory_setpoint_s sp = {0, {NAN, 0.0f, -1.0f}, {0.0f, NAN, 0.0f}, 0.0f, NAN};
    const float hold[3] = {7.0f, 8.0f, 9.0f};
    KestrelReference r;
    kpx4_reference(&sp, hold, 0.02f, &r);
    CHECK(r.position[5][0] == 0.0f && r.position[5][1] == 8.0f && r.position[5][2] == 1.0f);
    CHECK(near(r.yaw, 1.5707963f) && r.yaw_rate == 0.0f);

    KestrelInnerOutput out;
    memset(&out, 0, sizeof out);
    out.total_thrust = 10.0f;
    out.torque[0] = 0.1f;
    out.torque[1] = 0.2f;
    out.torque[2] = -5.0f;
    struct vehicle_torque_setpoint_s torque;
    struct vehicle_thrust_setpoint_s thrust;
    const float max_torque[3] = {1.0f, 1.0f, 1.0f};
    kpx4_setpoints(&out, max_torque, 20.0f, &torque, &thrust);
    CHECK(near(torque.xyz[0], 0.1f) && near(torque.xyz[1], -0.2f) && torque.xyz[2] == 1.0f);
    CHECK(near(thrust.xyz[2], -0.5f));
}

void test_guides(void) {
    test_crazyflie();
    test_px4();
}
