/* Shared helpers of the host C test. */
#ifndef KESTREL_TEST_SUPPORT_H
#define KESTREL_TEST_SUPPORT_H

#include <stdbool.h>
#include <stddef.h>
#include <stdio.h>

#include "kestrel.h"

extern int failures;

static inline void fail_at(const char *file, int line, const char *what) {
    fprintf(stderr, "%s:%d: check failed: %s\n", file, line, what);
    failures++;
}

#define CHECK(cond)                                                                            \
    do {                                                                                       \
        if (!(cond)) fail_at(__FILE__, __LINE__, #cond);                                       \
    } while (0)

#define CHECK_EQ(a, b)                                                                         \
    do {                                                                                       \
        unsigned long long check_a_ = (unsigned long long)(a);                                 \
        unsigned long long check_b_ = (unsigned long long)(b);                                 \
        if (check_a_ != check_b_) {                                                            \
            fail_at(__FILE__, __LINE__, #a " == " #b);                                         \
            fprintf(stderr, "  %llu != %llu\n", check_a_, check_b_);                           \
        }                                                                                      \
    } while (0)

static inline bool all_finite(const float *x, size_t n) {
    for (size_t i = 0; i < n; i++) {
        if (!(x[i] - x[i] == 0.0f)) return false;
    }
    return true;
}

void test_closed_loop(KestrelController *c);
void test_golden(KestrelController *c, const char *path);
void test_guides(void);

#endif
