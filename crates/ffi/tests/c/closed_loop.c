/* A short closed loop from C: the cascade flies a rigid-body quadrotor model (Euler
 * integration at the inner rate, the controller's own vehicle parameters) from hover at
 * (0, 0, 1) m to a 1 m step in x with a 0.5 rad yaw, with the outer tick every 20th inner
 * tick and the setpoint handed over as firmware would. */
#include <math.h>
#include <string.h>

#include "test_support.h"

typedef struct {
    float p[3], v[3], eta[3], w[3];
} Body;

static void body_step(Body *b, const KestrelSettings *s, const KestrelInnerOutput *u, float dt) {
    const float m = s->vehicle.mass, g = s->vehicle.gravity;
    const float *J = s->vehicle.inertia;
    const float phi = b->eta[0], th = b->eta[1], psi = b->eta[2];
    /* Body z axis in the inertial frame (Z-Y-X Euler angles). */
    const float zb[3] = {
        cosf(psi) * sinf(th) * cosf(phi) + sinf(psi) * sinf(phi),
        sinf(psi) * sinf(th) * cosf(phi) - cosf(psi) * sinf(phi),
        cosf(th) * cosf(phi),
    };
    for (int i = 0; i < 3; i++) {
        float a = u->total_thrust / m * zb[i] - (i == 2 ? g : 0.0f);
        b->p[i] += dt * b->v[i];
        b->v[i] += dt * a;
    }
    const float p = b->w[0], q = b->w[1], r = b->w[2];
    const float eta_dot[3] = {
        p + (q * sinf(phi) + r * cosf(phi)) * tanf(th),
        q * cosf(phi) - r * sinf(phi),
        (q * sinf(phi) + r * cosf(phi)) / cosf(th),
    };
    const float w_dot[3] = {
        (u->torque[0] - (q * J[2] * r - r * J[1] * q)) / J[0],
        (u->torque[1] - (r * J[0] * p - p * J[2] * r)) / J[1],
        (u->torque[2] - (p * J[1] * q - q * J[0] * p)) / J[2],
    };
    for (int i = 0; i < 3; i++) {
        b->eta[i] += dt * eta_dot[i];
        b->w[i] += dt * w_dot[i];
    }
}

void test_closed_loop(KestrelController *c) {
    KestrelSettings s;
    CHECK_EQ(kestrel_settings_default(&s), KESTREL_STATUS_OK);
    CHECK_EQ(kestrel_controller_configure(c, &s, NULL), KESTREL_STATUS_OK);
    float inner_period = 0.0f, outer_period = 0.0f;
    CHECK_EQ(kestrel_controller_periods(c, &inner_period, &outer_period), KESTREL_STATUS_OK);
    Body b;
    memset(&b, 0, sizeof b);
    b.p[2] = 1.0f;
    KestrelReference reference;
    CHECK_EQ(kestrel_reference_hold(&reference, 1.0f, 0.0f, 1.0f, 0.5f), KESTREL_STATUS_OK);
    KestrelSetpoint setpoint;
    memset(&setpoint, 0, sizeof setpoint);
    int faulted = 0;
    float setpoint_age = 0.0f;
    const int ticks = 6000; /* 6 s */
    for (int k = 0; k < ticks; k++) {
        KestrelState state;
        memcpy(state.position, b.p, sizeof b.p);
        memcpy(state.velocity, b.v, sizeof b.v);
        memcpy(state.attitude, b.eta, sizeof b.eta);
        memcpy(state.body_rate, b.w, sizeof b.w);
        if (k % (int)s.inner_ticks_per_outer == 0) {
            KestrelOuterOutput outer;
            CHECK_EQ(kestrel_outer_tick(c, &state, &reference, 0.0f, &outer), KESTREL_STATUS_OK);
            setpoint = outer.setpoint;
            setpoint_age = 0.0f;
            faulted += outer.faults.input != 0 || outer.faults.mpc != 0 || outer.faults.flatness != 0;
        }
        KestrelInnerTiming timing = {
            .dt = inner_period, .measurement_age = 0.0f, .setpoint_age = setpoint_age};
        KestrelInnerOutput out;
        CHECK_EQ(kestrel_inner_tick(c, &state, &setpoint, &timing, &out), KESTREL_STATUS_OK);
        faulted += out.faults.input != 0 || out.faults.attitude != 0;
        body_step(&b, &s, &out, inner_period);
        setpoint_age += inner_period;
    }
    printf("closed loop: after %d ticks position (%.4f, %.4f, %.4f) m, yaw %.4f rad, %d faulted "
           "ticks\n",
           ticks, (double)b.p[0], (double)b.p[1], (double)b.p[2], (double)b.eta[2], faulted);
    CHECK(fabsf(b.p[0] - 1.0f) < 0.02f);
    CHECK(fabsf(b.p[1]) < 0.02f);
    CHECK(fabsf(b.p[2] - 1.0f) < 0.02f);
    CHECK(fabsf(b.eta[2] - 0.5f) < 0.02f);
    CHECK_EQ(faulted, 0);
}
