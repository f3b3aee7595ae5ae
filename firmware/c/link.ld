/* The C firmware image on mps2-an386 (Cortex-M4F), the memory map of firmware/memory.x:
   code in SSRAM1 at 0 (the "flash"), data in SSRAM2/3 at 0x2000_0000. */
MEMORY
{
  FLASH : ORIGIN = 0x00000000, LENGTH = 4M
  RAM   : ORIGIN = 0x20000000, LENGTH = 4M
}

ENTRY(kestrel_c_reset)

SECTIONS
{
  .vector_table ORIGIN(FLASH) : { KEEP(*(.vector_table)) } > FLASH
  .text : { *(.text .text.*) } > FLASH
  .rodata : ALIGN(4) { *(.rodata .rodata.*) . = ALIGN(4); } > FLASH
  .ARM.exidx : { *(.ARM.exidx .ARM.exidx.* .gnu.linkonce.armexidx.*) } > FLASH
  .data : ALIGN(4) { _data_start = .; *(.data .data.*) . = ALIGN(4); _data_end = .; } > RAM AT > FLASH
  _data_load = LOADADDR(.data);
  .bss (NOLOAD) : ALIGN(8) { _bss_start = .; *(.bss .bss.* COMMON) . = ALIGN(4); _bss_end = .; } > RAM
  /* The stack: 64 KiB below the end of the first MiB of RAM. */
  _stack_top = ORIGIN(RAM) + 1M;
  _stack_bottom = _stack_top - 64K;
  ASSERT(_bss_end <= _stack_bottom, "RAM overflows into the stack")
}
