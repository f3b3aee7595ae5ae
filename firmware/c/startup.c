/* Reset, vector table and semihosting of the C firmware image (no vendor CMSIS). */
#include <stdint.h>
#include <string.h>

#include "board.h"

extern uint32_t _data_start, _data_end, _data_load, _bss_start, _bss_end, _stack_top;
int main(void);

static int semihost(int op, const void *arg) {
    register int r0 __asm__("r0") = op;
    register const void *r1 __asm__("r1") = arg;
    __asm__ volatile("bkpt 0xab" : "+r"(r0) : "r"(r1) : "memory");
    return r0;
}

/* Semihosting stdout: SYS_OPEN of ":tt" for writing, then SYS_WRITE (QEMU prints SYS_WRITE0
 * text on its stderr, stdout is what the host parses). */
void board_write(const char *text) {
    static int console = -1;
    if (console < 0) {
        const uint32_t open[3] = {(uint32_t)(uintptr_t)":tt", 4u /* "w" */, 3u};
        console = semihost(0x01 /* SYS_OPEN */, open);
    }
    const uint32_t write[3] = {(uint32_t)console, (uint32_t)(uintptr_t)text, (uint32_t)strlen(text)};
    semihost(0x05 /* SYS_WRITE */, write);
}

void board_exit(uint32_t status) {
    const uint32_t block[2] = {0x20026u /* ADP_Stopped_ApplicationExit */, status};
    semihost(0x20 /* SYS_EXIT_EXTENDED */, block);
    for (;;) {
    }
}

void kestrel_c_reset(void) {
    memcpy(&_data_start, &_data_load, (size_t)((char *)&_data_end - (char *)&_data_start));
    memset(&_bss_start, 0, (size_t)((char *)&_bss_end - (char *)&_bss_start));
    /* CPACR: full access to CP10 and CP11 (the FPU), before any float instruction. */
    *(volatile uint32_t *)0xE000ED88u |= 0xFu << 20;
    __asm__ volatile("dsb\n isb" ::: "memory");
    board_exit((uint32_t)main());
}

static void fault(void) {
    board_write("C image: HardFault\n");
    board_exit(102);
}

__attribute__((section(".vector_table"), used)) static void (*const vector_table[16])(void) = {
    (void (*)(void))(&_stack_top), kestrel_c_reset, fault, fault, fault, fault, fault, 0, 0, 0, 0,
    fault, fault, 0, fault, fault,
};
