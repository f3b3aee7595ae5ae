/* The frame and unit conversions of a PX4 module that runs Kestrel (docs/c-api.md,
 * "PX4"). PX4 is NED (inertial) / FRD (body); Kestrel is z-up (x east, y north: ENU) /
 * FLU. The module calls these from C++ (extern "C"); the host C test compiles and checks
 * them with guides/px4_types.h standing in for the uORB headers. */
#include <math.h>

#include "kestrel.h"
#include "px4_types.h"

#define KPX4_PI 3.14159265358979f

static float kpx4_wrap(float a) {
    while (a > KPX4_PI) a -= 2.0f * KPX4_PI;
    while (a <= -KPX4_PI) a += 2.0f * KPX4_PI;
    return a;
}

/* NED -> ENU: (x, y, z) -> (y, x, -z). */
static void kpx4_ned_to_enu(const float ned[3], float enu[3]) {
    enu[0] = ned[1];
    enu[1] = ned[0];
    enu[2] = -ned[2];
}

void kpx4_state(const struct vehicle_local_position_s *lp, const struct vehicle_attitude_s *att,
                const struct vehicle_angular_velocity_s *rate, KestrelState *out) {
    const float p[3] = {lp->x, lp->y, lp->z}, v[3] = {lp->vx, lp->vy, lp->vz};
    kpx4_ned_to_enu(p, out->position);
    kpx4_ned_to_enu(v, out->velocity);
    const float w = att->q[0], x = att->q[1], y = att->q[2], z = att->q[3];
    /* Z-Y-X Euler angles of the FRD->NED rotation. */
    const float roll = atan2f(2.0f * (w * x + y * z), 1.0f - 2.0f * (x * x + y * y));
    float s = 2.0f * (w * y - z * x);
    s = s > 1.0f ? 1.0f : (s < -1.0f ? -1.0f : s);
    const float pitch = asinf(s);
    const float yaw = atan2f(2.0f * (w * z + x * y), 1.0f - 2.0f * (y * y + z * z));
    /* FLU->ENU: roll kept, pitch and yaw mirrored, yaw measured from east. */
    out->attitude[0] = roll;
    out->attitude[1] = -pitch;
    out->attitude[2] = kpx4_wrap(0.5f * KPX4_PI - yaw);
    /* FRD -> FLU body rates. */
    out->body_rate[0] = rate->xyz[0];
    out->body_rate[1] = -rate->xyz[1];
    out->body_rate[2] = -rate->xyz[2];
}

/* A single trajectory setpoint -> the 20-sample preview, moved on at its velocity (NAN
 * velocity components count as 0; a NAN position component holds `hold_enu`). */
void kpx4_reference(const struct trajectory_setpoint_s *sp, const float hold_enu[3],
                    float outer_period, KestrelReference *out) {
    float p[3], v[3];
    kpx4_ned_to_enu(sp->position, p);
    kpx4_ned_to_enu(sp->velocity, v);
    for (int a = 0; a < 3; a++) {
        if (isnan(p[a])) p[a] = hold_enu[a];
        if (isnan(v[a])) v[a] = 0.0f;
    }
    for (int i = 0; i < KESTREL_HORIZON; i++) {
        const float t = (float)(i + 1) * outer_period;
        for (int a = 0; a < 3; a++) {
            out->position[i][a] = p[a] + v[a] * t;
            out->velocity[i][a] = v[a];
        }
    }
    out->yaw = isnan(sp->yaw) ? 0.0f : kpx4_wrap(0.5f * KPX4_PI - sp->yaw);
    out->yaw_rate = isnan(sp->yawspeed) ? 0.0f : -sp->yawspeed;
}

/* Kestrel's command -> normalized PX4 setpoints. `max_torque` (N m per FLU axis) and
 * `max_thrust` (N, all rotors) are the vehicle's actuator limits the allocator's
 * normalization refers to. */
void kpx4_setpoints(const KestrelInnerOutput *out, const float max_torque[3], float max_thrust,
                    struct vehicle_torque_setpoint_s *torque,
                    struct vehicle_thrust_setpoint_s *thrust) {
    const float frd[3] = {out->torque[0], -out->torque[1], -out->torque[2]};
    for (int a = 0; a < 3; a++) {
        float n = frd[a] / max_torque[a];
        torque->xyz[a] = n > 1.0f ? 1.0f : (n < -1.0f ? -1.0f : n);
    }
    float t = out->total_thrust / max_thrust;
    t = t > 1.0f ? 1.0f : (t < 0.0f ? 0.0f : t);
    thrust->xyz[0] = 0.0f;
    thrust->xyz[1] = 0.0f;
    thrust->xyz[2] = -t;
}
