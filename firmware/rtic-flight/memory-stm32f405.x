/* STM32F405xG: 1 MiB flash at 0x0800_0000, 128 KiB SRAM (SRAM1 112 KiB + SRAM2 16 KiB,
   contiguous) at 0x2000_0000 and 64 KiB core-coupled memory (CCM) at 0x1000_0000.

   The statics (the controller object, RTIC's task state, the plant) are in SRAM. The
   stack is in CCM: only the CPU reaches CCM (no DMA), which a stack never needs, and a
   stack that overflows its 64 KiB runs into unmapped memory below 0x1000_0000 and faults
   at once instead of overwriting the statics. DMA buffers stay in SRAM (statics). */
MEMORY
{
  FLASH  : ORIGIN = 0x08000000, LENGTH = 1024K
  RAM    : ORIGIN = 0x20000000, LENGTH = 128K
  CCMRAM : ORIGIN = 0x10000000, LENGTH = 64K
}

_stack_start = ORIGIN(CCMRAM) + LENGTH(CCMRAM);
_stack_end = ORIGIN(CCMRAM);
