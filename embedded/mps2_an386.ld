/* Linker script for the elsync processor-in-the-loop images on QEMU's mps2-an386 (Cortex-M4F).
 * Memory map of the AN386 FPGA image (as QEMU models it): ZBT SSRAM1, 4 MiB at 0x00000000 (code,
 * vector table, read-only data; QEMU loads the ELF there) and ZBT SSRAM2/3, 4 MiB at 0x20000000
 * (data, bss, heap-free, stack at the top). No heap: the library and the harness never allocate. */
ENTRY(Reset_Handler)

MEMORY
{
  CODE (rx)  : ORIGIN = 0x00000000, LENGTH = 4M
  RAM  (rwx) : ORIGIN = 0x20000000, LENGTH = 4M
}

STACK_SIZE = 0x10000;

SECTIONS
{
  .text :
  {
    KEEP(*(.vectors))
    *(.text .text.*)
    *(.rodata .rodata.*)
    . = ALIGN(4);
  } > CODE

  .ARM.extab : { *(.ARM.extab* .gnu.linkonce.armextab.*) } > CODE
  .ARM.exidx :
  {
    __exidx_start = .;
    *(.ARM.exidx* .gnu.linkonce.armexidx.*)
    __exidx_end = .;
  } > CODE

  . = ALIGN(4);
  __data_load = .;
  .data : AT(__data_load)
  {
    __data_start = .;
    *(.data .data.*)
    . = ALIGN(4);
    __data_end = .;
  } > RAM

  .bss (NOLOAD) :
  {
    __bss_start = .;
    *(.bss .bss.* COMMON)
    . = ALIGN(4);
    __bss_end = .;
  } > RAM

  .stack (NOLOAD) :
  {
    . = ALIGN(8);
    __stack_limit = .;
    . = . + STACK_SIZE;
    . = ALIGN(8);
    __stack_top = .;
  } > RAM

  /* newlib's sbrk is not linked (no heap); keep the symbol for libraries that mention it. */
  end = __stack_limit;
}
