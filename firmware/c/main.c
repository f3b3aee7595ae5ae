/* The C firmware image: the golden vectors of firmware/golden/ replayed through the
 * Kestrel C ABI (kestrel.h, the thumbv7em static library of crates/ffi) on the
 * Cortex-M4F, as a C flight stack would call it: the controller in a static, configured
 * once per window, outer tick every 20th inner tick, the setpoint handed over.
 *
 * It checks every GF = [U_z, tau] against the host's f32 and f64 runs with the tolerances
 * of the Rust golden image, prints the FNV-1a digest of all GF bit patterns (the Rust
 * golden image prints the same digest: equal digests mean bit-identical outputs), and
 * measures each tick's instructions (SysTick under -icount, as firmware/src/clock.rs)
 * and stack (painting), and the configuration's. Exit status 0 only when every check
 * passed. */
#include <stdint.h>
#include <stdlib.h>
#include <string.h>

#include "board.h"
#include "kestrel.h"

extern const uint8_t golden_asmc[], golden_asmc_end[], golden_smc[], golden_smc_end[];
extern const uint8_t golden_flight_asmc[], golden_flight_asmc_end[], golden_flight_smc[],
    golden_flight_smc_end[];
extern uint32_t _stack_bottom;

#define TICK_BYTES (12 * 4 + 4 * 4 + 4 * 8)
#define REFERENCE_BYTES (6 * 4)
#define MAX_TICKS 16384
#define STACK_WINDOW (32 * 1024)
#define PAINT 0xCCCCCCCCu

static _Alignas(KESTREL_CONTROLLER_ALIGN) uint8_t storage[KESTREL_CONTROLLER_SIZE];

/* ---- console ------------------------------------------------------------------------ */

static char line[160];
static size_t line_len;

static void put(const char *s) {
    while (*s && line_len + 1 < sizeof line) line[line_len++] = *s++;
}
static void put_u64(uint64_t v) {
    char buf[24];
    int n = 0;
    do {
        buf[n++] = (char)('0' + v % 10u);
        v /= 10u;
    } while (v);
    while (n) {
        char c[2] = {buf[--n], 0};
        put(c);
    }
}
static void put_hex(uint64_t v) {
    for (int i = 60; i >= 0; i -= 4) {
        char c[2] = {"0123456789abcdef"[(v >> i) & 0xFu], 0};
        put(c);
    }
}
static void end_line(void) {
    line[line_len++] = '\n';
    line[line_len] = 0;
    board_write(line);
    line_len = 0;
}
static void figure(const char *name, uint64_t value) {
    put("FIGURE ");
    put(name);
    put(" ");
    put_u64(value);
    end_line();
}
static _Noreturn void fail(const char *what) {
    put("FAILED: ");
    put(what);
    end_line();
    board_exit(1);
}

/* ---- instruction clock and stack ---------------------------------------------------- */

#define SYST_CSR (*(volatile uint32_t *)0xE000E010u)
#define SYST_RVR (*(volatile uint32_t *)0xE000E014u)
#define SYST_CVR (*(volatile uint32_t *)0xE000E018u)
/* SysTick counts 8 per 5 instructions under -icount shift=6 (firmware/src/clock.rs). */
static uint32_t clock_overhead;

static inline uint32_t clock_now(void) { return SYST_CVR; }
static inline uint32_t clock_counts(uint32_t start) {
    return (start - clock_now()) & 0x00FFFFFFu;
}
static void clock_start(void) {
    SYST_RVR = 0x00FFFFFFu;
    SYST_CVR = 0;
    SYST_CSR = 5u; /* enable, core clock, no interrupt */
    clock_overhead = UINT32_MAX;
    for (int i = 0; i < 4; i++) {
        uint32_t t = clock_now();
        uint32_t c = clock_counts(t);
        clock_overhead = c < clock_overhead ? c : clock_overhead;
    }
}
static uint32_t instructions(uint32_t counts) {
    counts = counts > clock_overhead ? counts - clock_overhead : 0u;
    return (uint32_t)(((uint64_t)counts * 5u + 4u) / 8u);
}

static uint32_t *paint_bottom;
static uintptr_t paint_top;

static inline uintptr_t stack_pointer(void) {
    uintptr_t sp;
    __asm__ volatile("mov %0, sp" : "=r"(sp));
    return sp;
}
/* Paints the window below the caller's stack pointer; call right before the region. */
static inline __attribute__((always_inline)) void paint(void) {
    paint_top = stack_pointer() & ~(uintptr_t)3u;
    uintptr_t bottom = paint_top - STACK_WINDOW;
    uintptr_t limit = (uintptr_t)&_stack_bottom;
    paint_bottom = (uint32_t *)(bottom < limit ? limit : bottom);
    for (volatile uint32_t *p = paint_bottom; (uintptr_t)p < paint_top; p++) *p = PAINT;
}
static size_t stack_used(void) {
    const uint32_t *p = paint_bottom;
    while ((uintptr_t)p < paint_top && *p == PAINT) p++;
    if (p == paint_bottom) fail("a region overflowed the painted stack window");
    return (size_t)(paint_top - (uintptr_t)p);
}

/* ---- statistics --------------------------------------------------------------------- */

typedef struct {
    uint32_t samples[MAX_TICKS];
    size_t n;
} Stats;

/* The tick figures of one preset (paper or flight). */
typedef struct {
    Stats inner, outer;
    size_t stack_peak;
    uint32_t configure_instructions;
} PresetTicks;

static PresetTicks paper_ticks, flight_ticks;

static int by_value(const void *a, const void *b) {
    uint32_t x = *(const uint32_t *)a, y = *(const uint32_t *)b;
    return (x > y) - (x < y);
}
static void record(Stats *s, uint32_t v) {
    if (s->n >= MAX_TICKS) fail("too many ticks for the statistics");
    s->samples[s->n++] = v;
}
static void report(Stats *s, const char *prefix) {
    qsort(s->samples, s->n, sizeof s->samples[0], by_value);
    char name[96];
    size_t len = strlen(prefix);
    memcpy(name, prefix, len);
    memcpy(name + len, "_instructions_median", 21);
    figure(name, s->n ? s->samples[(s->n - 1) / 2] : 0u);
    memcpy(name + len, "_instructions_worst", 20);
    figure(name, s->n ? s->samples[s->n - 1] : 0u);
    memcpy(name + len, "_ticks", 7);
    figure(name, s->n);
}

/* ---- golden replay ------------------------------------------------------------------ */

static uint32_t rd_u32(const uint8_t *p) {
    uint32_t x;
    memcpy(&x, p, sizeof x);
    return x;
}
static float rd_f32(const uint8_t *p) {
    float x;
    memcpy(&x, p, sizeof x);
    return x;
}
static double rd_f64(const uint8_t *p) {
    double x;
    memcpy(&x, p, sizeof x);
    return x;
}
static float absf(float x) { return x < 0.0f ? -x : x; }
static double absd(double x) { return x < 0.0 ? -x : x; }

static uint64_t digest = 0xcbf29ce484222325u; /* FNV-1a 64 offset basis */
static void digest_word(uint32_t w) {
    for (int i = 0; i < 4; i++) {
        digest ^= (w >> (8 * i)) & 0xFFu;
        digest *= 0x100000001b3u;
    }
}

static uint32_t ticks_total, mismatches, not_bit_identical;
static size_t configure_stack;
static uint32_t configure_instructions;

static void replay(const uint8_t *data, const uint8_t *end) {
    const size_t len = (size_t)(end - data);
    if (len < 24 || memcmp(data, "KGV1", 4) != 0) fail("golden file: bad header");
    const uint32_t horizon = rd_u32(data + 4), per_outer = rd_u32(data + 8),
                   windows = rd_u32(data + 12), kind = rd_u32(data + 20);
    /* 0, 1: MPC-ASMC, MPC-SMC with the paper preset; 2, 3: the same with the flight preset. */
    if (horizon != KESTREL_HORIZON || kind > 3u) fail("golden file for another cascade");
    size_t at = 24;
    KestrelSettings s;
    PresetTicks *figures;
    if (kind < 2u) {
        kestrel_settings_default(&s);
        figures = &paper_ticks;
    } else {
        kestrel_settings_flight(&s);
        figures = &flight_ticks;
    }
    s.attitude.adaptation_enabled = kind % 2u == 0u ? 1u : 0u;
    if (per_outer != s.inner_ticks_per_outer) fail("golden file: other inner rate");
    for (uint32_t w = 0; w < windows; w++) {
        if (at + 8 > len) fail("golden file truncated");
        const uint32_t ticks = rd_u32(data + at);
        at += 8;
        const size_t references = at;
        at += ((ticks + per_outer - 1) / per_outer + horizon - 1) * REFERENCE_BYTES;
        if (at + (size_t)ticks * TICK_BYTES > len) fail("golden file truncated");

        KestrelController *c = NULL;
        paint();
        uint32_t t0 = clock_now();
        KestrelStatus init = kestrel_controller_init(storage, sizeof storage, &c);
        KestrelStatus conf = kestrel_controller_configure(c, &s, NULL);
        uint32_t counts = clock_counts(t0);
        size_t used = stack_used();
        if (init != KESTREL_STATUS_OK || conf != KESTREL_STATUS_OK) fail("configuration");
        const uint32_t configure = instructions(counts);
        if (configure > configure_instructions) configure_instructions = configure;
        if (configure > figures->configure_instructions) figures->configure_instructions = configure;
        configure_stack = used > configure_stack ? used : configure_stack;
        float inner_period = 0.0f, outer_period = 0.0f;
        kestrel_controller_periods(c, &inner_period, &outer_period);

        static KestrelReference reference;
        KestrelSetpoint setpoint;
        memset(&setpoint, 0, sizeof setpoint);
        for (uint32_t k = 0; k < ticks; k++, at += TICK_BYTES) {
            KestrelState state;
            memcpy(&state, data + at, sizeof state); /* 12 f32: p, v, eta, omega */
            const bool outer_due = k % per_outer == 0;
            if (outer_due) {
                const uint8_t *r = data + references + (k / per_outer) * REFERENCE_BYTES;
                for (size_t i = 0; i < KESTREL_HORIZON; i++, r += REFERENCE_BYTES) {
                    memcpy(reference.position[i], r, 12);
                    memcpy(reference.velocity[i], r + 12, 12);
                }
                reference.yaw = 0.0f;
                reference.yaw_rate = 0.0f;
            }
            const KestrelInnerTiming timing = {
                .dt = inner_period, .measurement_age = 0.0f, .setpoint_age = 0.0f};
            KestrelOuterOutput outer;
            KestrelInnerOutput out;
            KestrelStatus so = KESTREL_STATUS_OK;
            paint();
            uint32_t start = clock_now();
            if (outer_due) {
                so = kestrel_outer_tick(c, &state, &reference, 0.0f, &outer);
                setpoint = outer.setpoint;
            }
            KestrelStatus si = kestrel_inner_tick(c, &state, &setpoint, &timing, &out);
            uint32_t n = clock_counts(start);
            size_t used_tick = stack_used();
            if (used_tick > figures->stack_peak) figures->stack_peak = used_tick;
            record(outer_due ? &figures->outer : &figures->inner, instructions(n));

            bool bad = so != KESTREL_STATUS_OK || si != KESTREL_STATUS_OK ||
                       out.faults.input || out.faults.attitude ||
                       (outer_due && (outer.faults.input || outer.faults.mpc ||
                                      outer.faults.flatness));
            const float gf[4] = {out.thrust, out.torque[0], out.torque[1], out.torque[2]};
            bool same = true;
            for (int i = 0; i < 4; i++) {
                const float h32 = rd_f32(data + at + 48 + 4 * i);
                const double h64 = rd_f64(data + at + 64 + 8 * i);
                uint32_t bits, hbits;
                memcpy(&bits, &gf[i], 4);
                memcpy(&hbits, &h32, 4);
                digest_word(bits);
                same &= bits == hbits;
                bad |= !(absf(gf[i] - h32) <= 4e-6f + 5e-7f * absf(h32));
                bad |= !(absd((double)gf[i] - h64) <= 3e-5 + 5e-6 * absd(h64));
            }
            not_bit_identical += !same;
            mismatches += bad;
            ticks_total++;
        }
    }
    if (at != len) fail("golden file: trailing bytes");
}

int main(void) {
    clock_start();
    replay(golden_asmc, golden_asmc_end);
    replay(golden_smc, golden_smc_end);
    replay(golden_flight_asmc, golden_flight_asmc_end);
    replay(golden_flight_smc, golden_flight_smc_end);
    put("golden digest: ");
    put_hex(digest);
    end_line();
    put("C image: ");
    put_u64(ticks_total);
    put(" ticks, ");
    put_u64(not_bit_identical);
    put(" not bit-identical to the host f32 run, ");
    put_u64(mismatches);
    put(" outside tolerance");
    end_line();
    figure("c_golden_ticks", ticks_total);
    report(&paper_ticks.inner, "c_paper_inner_tick");
    report(&paper_ticks.outer, "c_paper_outer_tick");
    figure("c_paper_cascade_stack_bytes", paper_ticks.stack_peak);
    report(&flight_ticks.inner, "c_flight_inner_tick");
    report(&flight_ticks.outer, "c_flight_outer_tick");
    figure("c_flight_cascade_stack_bytes", flight_ticks.stack_peak);
    figure("c_construction_instructions", configure_instructions);
    figure("c_paper_construction_instructions", paper_ticks.configure_instructions);
    figure("c_flight_construction_instructions", flight_ticks.configure_instructions);
    figure("c_construction_stack_bytes", configure_stack);
    figure("c_controller_storage_bytes", sizeof storage);
    return mismatches == 0 && ticks_total > 0 ? 0 : 1;
}
