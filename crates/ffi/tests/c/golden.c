/* Replays a golden-vector file of the firmware image (layout: firmware/golden-gen) through
 * the C ABI with split ticks and compares every GF = [U_z, tau] with the host's f32 and f64
 * runs of the Rust cascade, with the tolerances of the firmware's golden image. */
#include <math.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "test_support.h"

#define TICK_BYTES (12 * 4 + 4 * 4 + 4 * 8)
#define REFERENCE_BYTES (6 * 4)

typedef struct {
    const uint8_t *data;
    size_t len, at;
    bool truncated;
} Reader;

static const uint8_t *take(Reader *r, size_t n) {
    if (r->at + n > r->len) {
        r->truncated = true;
        return NULL;
    }
    const uint8_t *p = r->data + r->at;
    r->at += n;
    return p;
}

static uint32_t u32(Reader *r) {
    const uint8_t *p = take(r, 4);
    return p ? (uint32_t)p[0] | (uint32_t)p[1] << 8 | (uint32_t)p[2] << 16 | (uint32_t)p[3] << 24
             : 0u;
}

static float f32(Reader *r) {
    uint32_t bits = u32(r);
    float x;
    memcpy(&x, &bits, sizeof x);
    return x;
}

static double f64(Reader *r) {
    uint64_t lo = u32(r), hi = u32(r);
    uint64_t bits = lo | hi << 32;
    double x;
    memcpy(&x, &bits, sizeof x);
    return x;
}

void test_golden(KestrelController *c, const char *path) {
    FILE *f = fopen(path, "rb");
    if (!f) {
        fail_at(__FILE__, __LINE__, path);
        return;
    }
    static uint8_t data[4 << 20];
    size_t len = fread(data, 1, sizeof data, f);
    fclose(f);
    Reader r = {data, len, 0, false};
    const uint8_t *magic = take(&r, 4);
    CHECK(magic && memcmp(magic, "KGV1", 4) == 0);
    uint32_t horizon = u32(&r), per_outer = u32(&r), windows = u32(&r);
    float inner_period_file = f32(&r);
    uint32_t kind = u32(&r);
    CHECK_EQ(horizon, KESTREL_HORIZON);
    /* 0, 1: MPC-ASMC, MPC-SMC with the paper preset; 2, 3: the same with the flight preset. */
    CHECK(kind <= 3u);

    KestrelSettings s;
    if (kind < 2u) {
        CHECK_EQ(kestrel_settings_default(&s), KESTREL_STATUS_OK);
    } else {
        CHECK_EQ(kestrel_settings_flight(&s), KESTREL_STATUS_OK);
    }
    s.attitude.adaptation_enabled = kind % 2u == 0u ? 1u : 0u;
    CHECK_EQ(per_outer, s.inner_ticks_per_outer);

    double worst32 = 0.0, worst64 = 0.0;
    unsigned long ticks_total = 0, not_bit_identical = 0, outside = 0;
    for (uint32_t w = 0; w < windows && !r.truncated; w++) {
        uint32_t ticks = u32(&r);
        (void)f32(&r); /* start time */
        size_t outer_ticks = (ticks + per_outer - 1) / per_outer;
        size_t references = r.at;
        r.at += (outer_ticks + horizon - 1) * REFERENCE_BYTES;
        if (r.at + (size_t)ticks * TICK_BYTES > r.len) {
            r.truncated = true;
            break;
        }
        KestrelController *fresh = NULL;
        CHECK_EQ(kestrel_controller_init(c, KESTREL_CONTROLLER_SIZE, &fresh), KESTREL_STATUS_OK);
        CHECK_EQ(kestrel_controller_configure(fresh, &s, NULL), KESTREL_STATUS_OK);
        float inner_period = 0.0f, outer_period = 0.0f;
        kestrel_controller_periods(fresh, &inner_period, &outer_period);
        CHECK(fabsf(inner_period - inner_period_file) <= 1e-6f * inner_period);
        KestrelReference reference;
        memset(&reference, 0, sizeof reference);
        KestrelSetpoint setpoint;
        memset(&setpoint, 0, sizeof setpoint);
        for (uint32_t k = 0; k < ticks; k++) {
            KestrelState state;
            float *fields[4] = {state.position, state.velocity, state.attitude, state.body_rate};
            for (int i = 0; i < 4; i++)
                for (int j = 0; j < 3; j++) fields[i][j] = f32(&r);
            float host32[4];
            double host64[4];
            for (int i = 0; i < 4; i++) host32[i] = f32(&r);
            for (int i = 0; i < 4; i++) host64[i] = f64(&r);
            bool bad = false;
            if (k % per_outer == 0) {
                size_t j = k / per_outer;
                Reader at = {data, len, references + j * REFERENCE_BYTES, false};
                for (size_t i = 0; i < horizon; i++) {
                    for (int a = 0; a < 3; a++) reference.position[i][a] = f32(&at);
                    for (int a = 0; a < 3; a++) reference.velocity[i][a] = f32(&at);
                }
                CHECK(!at.truncated);
                KestrelOuterOutput outer;
                CHECK_EQ(kestrel_outer_tick(fresh, &state, &reference, 0.0f, &outer),
                         KESTREL_STATUS_OK);
                bad |= outer.faults.input || outer.faults.mpc || outer.faults.flatness;
                setpoint = outer.setpoint;
            }
            KestrelInnerTiming timing = {
                .dt = inner_period, .measurement_age = 0.0f, .setpoint_age = 0.0f};
            KestrelInnerOutput out;
            CHECK_EQ(kestrel_inner_tick(fresh, &state, &setpoint, &timing, &out),
                     KESTREL_STATUS_OK);
            bad |= out.faults.input || out.faults.attitude;
            const float gf[4] = {out.thrust, out.torque[0], out.torque[1], out.torque[2]};
            not_bit_identical += memcmp(gf, host32, sizeof gf) != 0;
            for (int i = 0; i < 4; i++) {
                double e32 = fabs((double)gf[i] - (double)host32[i]);
                double e64 = fabs((double)gf[i] - host64[i]);
                worst32 = e32 > worst32 ? e32 : worst32;
                worst64 = e64 > worst64 ? e64 : worst64;
                bad |= !(e32 <= 4e-6 + 5e-7 * fabs((double)host32[i]));
                bad |= !(e64 <= 3e-5 + 5e-6 * fabs(host64[i]));
            }
            if (bad && outside++ < 5) {
                fprintf(stderr, "golden %s window %u tick %u: GF %g %g %g %g, host f32 %g %g %g %g\n",
                        path, (unsigned)w, (unsigned)k, (double)gf[0], (double)gf[1],
                        (double)gf[2], (double)gf[3], (double)host32[0], (double)host32[1],
                        (double)host32[2], (double)host32[3]);
            }
            ticks_total++;
        }
    }
    CHECK(!r.truncated);
    CHECK_EQ(r.at, r.len);
    CHECK(ticks_total > 0);
    CHECK_EQ(outside, 0);
    printf("golden %s: %lu ticks, %lu not bit-identical to the host f32 run, max |C - host f32| = "
           "%.3e, max |C - host f64| = %.3e, %lu outside tolerance\n",
           path, ticks_total, not_bit_identical, worst32, worst64, outside);
}
