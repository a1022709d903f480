/* Start-up of the elsync processor-in-the-loop images on QEMU's RISC-V virt machine (rv32, machine
 * mode, -bios none: QEMU starts here at 0x80000000). Sets the global and stack pointers, enables
 * the FPU (mstatus.FS), zeroes .bss, runs main and exits through semihosting with its status. */
  .section .text.init, "ax"
  .globl _start
_start:
  .option push
  .option norelax
  la gp, __global_pointer$
  .option pop
  la sp, __stack_top
  li t0, 0x2000          /* mstatus.FS = initial: floating point on */
  csrs mstatus, t0
  fscsr zero
  la t0, __bss_start
  la t1, __bss_end
1:
  bgeu t0, t1, 2f
  sw zero, 0(t0)
  addi t0, t0, 4
  j 1b
2:
  call main
  call semihost_exit
3:
  j 3b
