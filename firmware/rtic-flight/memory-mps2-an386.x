/* QEMU's mps2-an386 (Cortex-M4F), cut down to the template's budget: the board has 4 MiB
   of code SRAM at 0x0000_0000 and 4 MiB of data SRAM at 0x2000_0000, of which the image
   may use 128 KiB as flash and 96 KiB as RAM. The linker fails when the code or the
   statics do not fit; the stack takes the rest of the 96 KiB below its top, and the image
   measures how much of it the tasks used (`rtic_stack_bytes`). */
MEMORY
{
  FLASH : ORIGIN = 0x00000000, LENGTH = 128K
  RAM   : ORIGIN = 0x20000000, LENGTH = 96K
}
