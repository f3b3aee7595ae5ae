/* Host stand-in for the uORB messages the PX4 conversions in px4_conversions.c read and
 * write: the fields (names, units, frames) of vehicle_local_position,
 * vehicle_attitude, vehicle_angular_velocity, trajectory_setpoint,
 * vehicle_torque_setpoint and vehicle_thrust_setpoint that are used. In a PX4 module the
 * generated <uORB/topics/...h> headers provide the real structs (C-compatible). */
#ifndef PX4_TYPES_H
#define PX4_TYPES_H

#include <stdint.h>

/* NED, m and m/s. */
struct vehicle_local_position_s { uint64_t timestamp_sample; float x, y, z, vx, vy, vz; };
/* Hamilton quaternion (w, x, y, z) rotating FRD body to NED. */
struct vehicle_attitude_s { uint64_t timestamp_sample; float q[4]; };
/* FRD body rates, rad/s. */
struct vehicle_angular_velocity_s { uint64_t timestamp_sample; float xyz[3]; };
/* NED; yaw rad from north, yawspeed rad/s; NAN = not controlled. */
struct trajectory_setpoint_s { uint64_t timestamp; float position[3], velocity[3], yaw, yawspeed; };
/* FRD, normalized to [-1, 1] of the allocator's effectiveness. */
struct vehicle_torque_setpoint_s { uint64_t timestamp, timestamp_sample; float xyz[3]; };
/* FRD, normalized: xyz[2] in [-1, 0] (negative = up). */
struct vehicle_thrust_setpoint_s { uint64_t timestamp, timestamp_sample; float xyz[3]; };

#endif
