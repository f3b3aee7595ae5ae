/* ARM MPS2 FPGA image AN386 (Cortex-M4F), as modelled by `qemu-system-arm -machine mps2-an386`:
   4 MiB ZBT SSRAM1 at 0x0000_0000 holds the code (it plays the role of flash) and
   4 MiB ZBT SSRAM2/3 at 0x2000_0000 the data. The budgets in docs/firmware.md are far
   below both, so a real Cortex-M4F part with 256 KiB flash / 64 KiB RAM fits the image. */
MEMORY
{
  FLASH : ORIGIN = 0x00000000, LENGTH = 4M
  RAM   : ORIGIN = 0x20000000, LENGTH = 4M
}
