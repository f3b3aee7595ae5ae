/* Host test of the Kestrel C ABI (kestrel.h), built by `cargo xtask test` with gcc under
 * AddressSanitizer and UndefinedBehaviorSanitizer against the host static library:
 * argument checks (NULL, size, alignment, wrong order), NaN inputs, a closed loop on a
 * rigid-body model, and the golden vectors of the firmware image. Any wrong result exits
 * with status 1; a sanitizer finding aborts. */
#include <math.h>
#include <stdio.h>
#include <string.h>

#include "kestrel.h"
#include "test_support.h"

int failures;

/* Controller storage, as firmware would hold it: static, aligned, exactly the size. */
static _Alignas(KESTREL_CONTROLLER_ALIGN) uint8_t storage[KESTREL_CONTROLLER_SIZE];
/* One extra byte so that storage_shifted + 1 is a misaligned block of the full size. */
static _Alignas(KESTREL_CONTROLLER_ALIGN) uint8_t storage_shifted[KESTREL_CONTROLLER_SIZE + 1];
/* Never passed to kestrel_controller_init. */
static _Alignas(KESTREL_CONTROLLER_ALIGN) uint8_t storage_never_initialized[KESTREL_CONTROLLER_SIZE];

static KestrelState hover_state(float z) {
    KestrelState s;
    memset(&s, 0, sizeof s);
    s.position[2] = z;
    return s;
}

static void test_storage_and_order(void) {
    KestrelController *c = NULL;
    CHECK_EQ(kestrel_controller_init(NULL, sizeof storage, &c), KESTREL_STATUS_NULL_POINTER);
    CHECK_EQ(kestrel_controller_init(storage, sizeof storage, NULL), KESTREL_STATUS_NULL_POINTER);
    CHECK_EQ(kestrel_controller_init(storage, sizeof storage - 1, &c),
             KESTREL_STATUS_STORAGE_TOO_SMALL);
    CHECK_EQ(kestrel_controller_init(storage_shifted + 1, KESTREL_CONTROLLER_SIZE, &c),
             KESTREL_STATUS_MISALIGNED);
    CHECK(c == NULL);
    CHECK_EQ(kestrel_settings_default(NULL), KESTREL_STATUS_NULL_POINTER);
    CHECK_EQ(kestrel_settings_flight(NULL), KESTREL_STATUS_NULL_POINTER);

    /* A block that was never initialized is refused by every call that takes it. */
    KestrelController *stranger = (KestrelController *)(void *)storage_never_initialized;
    KestrelSettings settings;
    CHECK_EQ(kestrel_settings_default(&settings), KESTREL_STATUS_OK);
    CHECK_EQ(kestrel_controller_configure(stranger, &settings, NULL),
             KESTREL_STATUS_NOT_INITIALIZED);
    KestrelState state = hover_state(1.0f);
    KestrelReference reference;
    CHECK_EQ(kestrel_reference_hold(&reference, 0.0f, 0.0f, 1.0f, 0.0f), KESTREL_STATUS_OK);
    KestrelOuterOutput outer;
    CHECK_EQ(kestrel_outer_tick(stranger, &state, &reference, 0.0f, &outer),
             KESTREL_STATUS_NOT_INITIALIZED);
    CHECK_EQ(kestrel_controller_reset(stranger), KESTREL_STATUS_NOT_INITIALIZED);
    CHECK_EQ(kestrel_controller_reset(NULL), KESTREL_STATUS_NULL_POINTER);

    CHECK_EQ(kestrel_controller_init(storage, sizeof storage, &c), KESTREL_STATUS_OK);
    CHECK(c == (KestrelController *)(void *)storage);

    /* Ticks before configure: they run (zero command, NOT_CONFIGURED faults) and say so. */
    memset(&outer, 0xA5, sizeof outer);
    CHECK_EQ(kestrel_outer_tick(c, &state, &reference, 0.0f, &outer),
             KESTREL_STATUS_NOT_CONFIGURED);
    CHECK_EQ(outer.faults.mpc, KESTREL_MPC_FAULT_NOT_CONFIGURED);
    CHECK(outer.setpoint.hover_relative_thrust == 0.0f);
    KestrelInnerTiming timing = {.dt = 0.001f, .measurement_age = 0.0f, .setpoint_age = 0.0f};
    KestrelInnerOutput inner;
    CHECK_EQ(kestrel_inner_tick(c, &state, &outer.setpoint, &timing, &inner),
             KESTREL_STATUS_NOT_CONFIGURED);
    CHECK_EQ(inner.faults.attitude, KESTREL_ATTITUDE_FAULT_NOT_CONFIGURED);
    CHECK(inner.torque[0] == 0.0f && inner.torque[1] == 0.0f && inner.torque[2] == 0.0f);
    float inner_period = -1.0f, outer_period = -1.0f;
    CHECK_EQ(kestrel_controller_periods(c, &inner_period, &outer_period),
             KESTREL_STATUS_NOT_CONFIGURED);
    CHECK(inner_period == -1.0f);
    CHECK_EQ(kestrel_controller_reset(c), KESTREL_STATUS_NOT_CONFIGURED);

    /* NULL and misaligned arguments of the ticks: nothing written. */
    CHECK_EQ(kestrel_outer_tick(NULL, &state, &reference, 0.0f, &outer),
             KESTREL_STATUS_NULL_POINTER);
    CHECK_EQ(kestrel_outer_tick(c, NULL, &reference, 0.0f, &outer), KESTREL_STATUS_NULL_POINTER);
    CHECK_EQ(kestrel_outer_tick(c, &state, NULL, 0.0f, &outer), KESTREL_STATUS_NULL_POINTER);
    CHECK_EQ(kestrel_outer_tick(c, &state, &reference, 0.0f, NULL), KESTREL_STATUS_NULL_POINTER);
    CHECK_EQ(kestrel_inner_tick(c, &state, &outer.setpoint, NULL, &inner),
             KESTREL_STATUS_NULL_POINTER);
    static _Alignas(8) uint8_t unaligned[sizeof(KestrelState) + 8];
    const KestrelState *bad_state = (const KestrelState *)(const void *)(unaligned + 1);
    CHECK_EQ(kestrel_inner_tick(c, bad_state, &outer.setpoint, &timing, &inner),
             KESTREL_STATUS_MISALIGNED);
    CHECK_EQ(kestrel_controller_init(storage, sizeof storage, &c), KESTREL_STATUS_OK);
}

/* One wrong setting each, for test_settings. */
static void spoil_mass(KestrelSettings *s) { s->vehicle.mass = -1.0f; }
static void spoil_inner_ticks(KestrelSettings *s) { s->inner_ticks_per_outer = 0u; }
static void spoil_sample_time(KestrelSettings *s) { s->mpc.sample_time = NAN; }
static void spoil_z_weights(KestrelSettings *s) {
    s->mpc.position_weight[2] = 0.0f;
    s->mpc.velocity_weight[2] = 0.0f;
    s->mpc.acceleration_weight[2] = 0.0f;
    s->mpc.acceleration_increment_weight[2] = 0.0f;
}
static void spoil_box(KestrelSettings *s) { s->mpc.acceleration_min[0] = 0.5f; }
static void spoil_k1(KestrelSettings *s) { s->attitude.k1[1] = -1.0f; }
static void spoil_inertia(KestrelSettings *s) { s->vehicle.inertia[2] = 0.0f; }
static void spoil_rotors(KestrelSettings *s) {
    s->rotors.enabled = 1u;
    s->rotors.thrust_max = 1.0f;
}
static void spoil_latency(KestrelSettings *s) { s->delays.latency = 0.5f; }
static void spoil_bounds(KestrelSettings *s) { s->input_bounds.position = INFINITY; }
static void spoil_dead_zone(KestrelSettings *s) {
    s->attitude.dead_zone_enabled = 1u;
    s->attitude.dead_zone[0] = 2.0f * s->attitude.boundary_layer[0]; /* wider than phi */
}
static void spoil_observer(KestrelSettings *s) { s->torque_observer.bandwidth = 1.0e4f; }
static void spoil_upper_bound(KestrelSettings *s) {
    s->attitude.upper_bound_enabled = 1u;
    s->attitude.upper_bound_a1[2] = 0.0f;
}

static void test_settings(KestrelController *c) {
    KestrelSettings s;
    KestrelSettingsError error = 12345u;
    CHECK_EQ(kestrel_settings_default(&s), KESTREL_STATUS_OK);
    CHECK(s.inner_ticks_per_outer == 20u && s.mpc.sample_time == 0.02f);
    CHECK(s.attitude.adaptation_enabled == 1u && s.rotors.enabled == 0u);

    CHECK_EQ(kestrel_controller_configure(c, NULL, &error), KESTREL_STATUS_NULL_POINTER);
    CHECK_EQ(kestrel_controller_configure(NULL, &s, &error), KESTREL_STATUS_NULL_POINTER);

    KestrelSettings bad = s;
    bad.estimator.enabled = 2u;
    CHECK_EQ(kestrel_controller_configure(c, &bad, &error), KESTREL_STATUS_INVALID_FLAG);
    bad = s;
    bad.estimator.thrust_scaling = 2u;
    CHECK_EQ(kestrel_controller_configure(c, &bad, &error), KESTREL_STATUS_INVALID_FLAG);
    bad = s;
    bad.attitude.dead_zone_enabled = 2u;
    CHECK_EQ(kestrel_controller_configure(c, &bad, &error), KESTREL_STATUS_INVALID_FLAG);
    bad = s;
    bad.attitude.upper_bound_enabled = 2u;
    CHECK_EQ(kestrel_controller_configure(c, &bad, &error), KESTREL_STATUS_INVALID_FLAG);

    /* The flight preset: estimator, rotors, delays and the adaptation safeguards on. */
    KestrelSettings flight;
    CHECK_EQ(kestrel_settings_flight(&flight), KESTREL_STATUS_OK);
    CHECK(flight.estimator.enabled == 1u && flight.estimator.thrust_scaling == 1u);
    CHECK(flight.rotors.enabled == 1u && flight.delays.latency == 0.01f);
    CHECK(flight.attitude.dead_zone_enabled == 1u && flight.attitude.leakage_enabled == 1u);
    CHECK(flight.attitude.upper_bound_enabled == 1u && flight.attitude.upper_bound_a0[0] == 10.0f);
    CHECK(flight.mpc.iteration_budget == 4u && flight.torque_observer.bandwidth == 10.0f);
    CHECK_EQ(kestrel_controller_configure(c, &flight, &error), KESTREL_STATUS_OK);

    struct {
        const char *what;
        void (*spoil)(KestrelSettings *);
        KestrelSettingsError expected;
    } cases[] = {
        {"negative mass", spoil_mass, KESTREL_SETTINGS_MASS},
        {"zero inner ticks", spoil_inner_ticks, KESTREL_SETTINGS_ZERO_INNER_TICKS},
        {"NaN sample time", spoil_sample_time, KESTREL_SETTINGS_MPC_SAMPLE_TIME},
        {"no z weight", spoil_z_weights, KESTREL_SETTINGS_MPC_HESSIAN},
        {"box without hover", spoil_box, KESTREL_SETTINGS_INCONSISTENT_LIMITS},
        {"negative k1", spoil_k1, KESTREL_SETTINGS_ATTITUDE_K1},
        {"zero inertia", spoil_inertia, KESTREL_SETTINGS_INERTIA},
        {"weak rotors", spoil_rotors, KESTREL_SETTINGS_ROTORS},
        {"latency above T_s", spoil_latency, KESTREL_SETTINGS_DELAYS},
        {"infinite position bound", spoil_bounds, KESTREL_SETTINGS_INPUT_BOUNDS},
        {"dead zone wider than the boundary layer", spoil_dead_zone,
         KESTREL_SETTINGS_ATTITUDE_DEAD_ZONE},
        {"zero adaptation bound", spoil_upper_bound, KESTREL_SETTINGS_ATTITUDE_UPPER_BOUND},
        {"observer faster than the inner loop", spoil_observer, KESTREL_SETTINGS_TORQUE_OBSERVER},
    };
    for (size_t i = 0; i < sizeof cases / sizeof cases[0]; i++) {
        bad = s;
        cases[i].spoil(&bad);
        error = 12345u;
        KestrelStatus status = kestrel_controller_configure(c, &bad, &error);
        if (status != KESTREL_STATUS_INVALID_SETTINGS || error != cases[i].expected) {
            fail_at(__FILE__, __LINE__, cases[i].what);
            fprintf(stderr, "  status %u error %u, expected error %u\n", (unsigned)status,
                    (unsigned)error, (unsigned)cases[i].expected);
        }
        float inner = 0.0f, outer = 0.0f;
        CHECK_EQ(kestrel_controller_periods(c, &inner, &outer), KESTREL_STATUS_NOT_CONFIGURED);
    }
    /* `error` is optional. */
    bad = s;
    spoil_mass(&bad);
    CHECK_EQ(kestrel_controller_configure(c, &bad, NULL), KESTREL_STATUS_INVALID_SETTINGS);

    error = 12345u;
    CHECK_EQ(kestrel_controller_configure(c, &s, &error), KESTREL_STATUS_OK);
    CHECK_EQ(error, KESTREL_SETTINGS_OK);
    float inner = 0.0f, outer = 0.0f;
    CHECK_EQ(kestrel_controller_periods(c, &inner, &outer), KESTREL_STATUS_OK);
    CHECK(outer == 0.02f && inner == 0.02f / 20.0f);
}

static void test_bad_numbers(KestrelController *c) {
    KestrelState state = hover_state(1.0f);
    KestrelReference reference;
    kestrel_reference_hold(&reference, 0.0f, 0.0f, 1.0f, 0.0f);
    KestrelOuterOutput outer;
    KestrelInnerOutput inner;
    KestrelInnerTiming timing = {.dt = 0.001f, .measurement_age = 0.0f, .setpoint_age = 0.0f};

    CHECK_EQ(kestrel_outer_tick(c, &state, &reference, 0.0f, &outer), KESTREL_STATUS_OK);
    CHECK_EQ(outer.faults.mpc, KESTREL_FAULT_NONE);
    CHECK(outer.mpc.valid && outer.mpc.status == KESTREL_QP_STATUS_OPTIMAL);
    CHECK(fabsf(outer.setpoint.hover_relative_thrust) < 1e-4f);

    KestrelState nan_position = state;
    nan_position.position[0] = NAN;
    CHECK_EQ(kestrel_outer_tick(c, &nan_position, &reference, 0.0f, &outer), KESTREL_STATUS_OK);
    CHECK_EQ(outer.faults.mpc, KESTREL_MPC_FAULT_NON_FINITE_STATE);
    CHECK(!outer.mpc.valid);
    CHECK(all_finite(&outer.setpoint.hover_relative_thrust, 8));

    KestrelReference nan_reference = reference;
    nan_reference.velocity[7][1] = NAN;
    CHECK_EQ(kestrel_outer_tick(c, &state, &nan_reference, 0.0f, &outer), KESTREL_STATUS_OK);
    CHECK_EQ(outer.faults.mpc, KESTREL_MPC_FAULT_NON_FINITE_REFERENCE);

    KestrelReference far = reference;
    far.position[19][0] = 1e6f;
    CHECK_EQ(kestrel_outer_tick(c, &state, &far, 0.0f, &outer), KESTREL_STATUS_OK);
    CHECK_EQ(outer.faults.input, KESTREL_INPUT_FAULT_REFERENCE);

    CHECK_EQ(kestrel_outer_tick(c, &state, &reference, NAN, &outer), KESTREL_STATUS_OK);
    CHECK_EQ(outer.faults.input, KESTREL_INPUT_FAULT_STALE_MEASUREMENT);
    CHECK_EQ(kestrel_outer_tick(c, &state, &reference, 0.05f, &outer), KESTREL_STATUS_OK);
    CHECK_EQ(outer.faults.input, KESTREL_INPUT_FAULT_STALE_MEASUREMENT);

    CHECK_EQ(kestrel_outer_tick(c, &state, &reference, 0.0f, &outer), KESTREL_STATUS_OK);
    CHECK_EQ(outer.faults.input, KESTREL_FAULT_NONE);
    KestrelSetpoint setpoint = outer.setpoint;

    KestrelState nan_rate = state;
    nan_rate.body_rate[2] = NAN;
    CHECK_EQ(kestrel_inner_tick(c, &nan_rate, &setpoint, &timing, &inner), KESTREL_STATUS_OK);
    CHECK_EQ(inner.faults.attitude, KESTREL_ATTITUDE_FAULT_NON_FINITE_BODY_RATE);
    CHECK(all_finite(inner.torque, 3));

    KestrelState nan_attitude = state;
    nan_attitude.attitude[1] = NAN;
    CHECK_EQ(kestrel_inner_tick(c, &nan_attitude, &setpoint, &timing, &inner), KESTREL_STATUS_OK);
    CHECK_EQ(inner.faults.attitude, KESTREL_ATTITUDE_FAULT_NON_FINITE_ATTITUDE);
    CHECK(all_finite(inner.torque, 3));

    KestrelSetpoint nan_setpoint = setpoint;
    nan_setpoint.roll = NAN;
    CHECK_EQ(kestrel_inner_tick(c, &state, &nan_setpoint, &timing, &inner), KESTREL_STATUS_OK);
    CHECK_EQ(inner.faults.attitude, KESTREL_ATTITUDE_FAULT_NON_FINITE_REFERENCE);
    CHECK(all_finite(inner.torque, 3));

    KestrelInnerTiming late = timing;
    late.setpoint_age = 1.0f;
    CHECK_EQ(kestrel_inner_tick(c, &state, &setpoint, &late, &inner), KESTREL_STATUS_OK);
    CHECK_EQ(inner.faults.input, KESTREL_INPUT_FAULT_STALE_SETPOINT);
    late = timing;
    late.measurement_age = INFINITY;
    CHECK_EQ(kestrel_inner_tick(c, &state, &setpoint, &late, &inner), KESTREL_STATUS_OK);
    CHECK_EQ(inner.faults.input, KESTREL_INPUT_FAULT_STALE_MEASUREMENT);
    late = timing;
    late.dt = 0.0f;
    CHECK_EQ(kestrel_inner_tick(c, &state, &setpoint, &late, &inner), KESTREL_STATUS_OK);
    CHECK_EQ(inner.faults.input, KESTREL_INPUT_FAULT_TIME_STEP);

    KestrelState spinning = state;
    spinning.body_rate[0] = 1e3f;
    CHECK_EQ(kestrel_inner_tick(c, &spinning, &setpoint, &timing, &inner), KESTREL_STATUS_OK);
    CHECK_EQ(inner.faults.input, KESTREL_INPUT_FAULT_BODY_RATE);
    CHECK(inner.torque[0] == 0.0f && inner.torque[1] == 0.0f && inner.torque[2] == 0.0f);

    /* Good input afterwards: no fault. */
    CHECK_EQ(kestrel_inner_tick(c, &state, &setpoint, &timing, &inner), KESTREL_STATUS_OK);
    CHECK_EQ(inner.faults.input, KESTREL_FAULT_NONE);
    CHECK_EQ(inner.faults.attitude, KESTREL_FAULT_NONE);
    CHECK_EQ(kestrel_controller_reset(c), KESTREL_STATUS_OK);
}

int main(int argc, char **argv) {
    CHECK_EQ(KESTREL_ABI_VERSION, 1u);
    CHECK_EQ(KESTREL_HORIZON, 20u);
    test_storage_and_order();
    KestrelController *c = NULL;
    CHECK_EQ(kestrel_controller_init(storage, sizeof storage, &c), KESTREL_STATUS_OK);
    test_settings(c);
    test_bad_numbers(c);
    test_closed_loop(c);
    test_guides();
    for (int i = 1; i < argc; i++) {
        test_golden(c, argv[i]);
    }
    if (argc < 2) {
        fail_at(__FILE__, __LINE__, "usage: kestrel_c_test GOLDEN_FILE...");
    }
    if (failures != 0) {
        fprintf(stderr, "kestrel C test: %d check(s) FAILED\n", failures);
        return 1;
    }
    printf("kestrel C test: all checks passed\n");
    return 0;
}
