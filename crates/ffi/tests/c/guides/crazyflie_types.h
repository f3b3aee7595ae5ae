/* Host stand-in for the parts of the Crazyflie firmware the integration in
 * crazyflie_controller.c uses: the field names and units of stabilizer_types.h
 * (state_t, sensorData_t, setpoint_t, control_t) and the FreeRTOS calls, reduced to what
 * the host C test needs to compile and run it. In the firmware, include
 * "stabilizer_types.h", "FreeRTOS.h" and "task.h" instead. */
#ifndef CRAZYFLIE_TYPES_H
#define CRAZYFLIE_TYPES_H

#include <stdint.h>

typedef struct { float x, y, z; } cf_vec3_t;
typedef struct { uint32_t timestamp; float roll, pitch, yaw; } attitude_t; /* degrees */
typedef struct { uint32_t timestamp; float x, y, z; } point_t;
typedef point_t velocity_t;
typedef struct { cf_vec3_t gyro; } sensorData_t;                          /* gyro: deg/s */
typedef struct { attitude_t attitude; point_t position; velocity_t velocity; } state_t;
typedef enum { modeDisable = 0, modeAbs, modeVelocity } stab_mode_t;
typedef struct {
    uint32_t timestamp;
    attitude_t attitude;
    point_t position;
    velocity_t velocity;
    struct { stab_mode_t x, y, z, roll, pitch, yaw; } mode;
} setpoint_t;
typedef enum { controlModeLegacy = 0, controlModeForceTorque = 1 } control_mode_t;
typedef struct {
    float thrustSi;
    float torqueX, torqueY, torqueZ;
    control_mode_t controlMode;
} control_t;
typedef uint32_t stabilizerStep_t;

/* FreeRTOS, single-threaded on the host. */
typedef uint32_t TickType_t;
#define taskENTER_CRITICAL() ((void)0)
#define taskEXIT_CRITICAL() ((void)0)

#endif
