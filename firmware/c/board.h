/* What the C firmware image needs from the board: console, exit, instruction clock. */
#ifndef KESTREL_C_BOARD_H
#define KESTREL_C_BOARD_H

#include <stdint.h>

void board_write(const char *text);
_Noreturn void board_exit(uint32_t status);

#endif
