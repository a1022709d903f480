/* Bare-metal start-up for the elsync processor-in-the-loop images (Cortex-M4F, mps2-an386).
 * Vector table, reset handler (enable the FPU, copy .data, zero .bss, paint the stack, call main,
 * leave QEMU through semihosting with main's status), and fault handlers that report and exit. */
  .syntax unified
  .cpu cortex-m4
  .fpu fpv4-sp-d16
  .thumb

  .section .vectors, "a", %progbits
  .align 2
  .global __vectors
__vectors:
  .word __stack_top
  .word Reset_Handler
  .word Fault_Handler      /* NMI */
  .word Fault_Handler      /* HardFault */
  .word Fault_Handler      /* MemManage */
  .word Fault_Handler      /* BusFault */
  .word Fault_Handler      /* UsageFault */
  .word 0, 0, 0, 0
  .word Fault_Handler      /* SVC */
  .word Fault_Handler      /* DebugMon */
  .word 0
  .word Fault_Handler      /* PendSV */
  .word SysTick_Handler    /* SysTick: weak, the fault handler unless a timer defines it */

  .weak SysTick_Handler
  .thumb_set SysTick_Handler, Fault_Handler

  .text
  .thumb_func
  .global Reset_Handler
  .type Reset_Handler, %function
Reset_Handler:
  /* CPACR: full access to CP10/CP11 (the FPU) before any floating-point instruction */
  ldr r0, =0xE000ED88
  ldr r1, [r0]
  orr r1, r1, #(0xF << 20)
  str r1, [r0]
  dsb
  isb
  /* FPSCR = 0: round to nearest, no flush-to-zero, no default NaN (IEEE 754 mode) */
  movs r0, #0
  vmsr fpscr, r0
  /* copy .data from its load address */
  ldr r0, =__data_start
  ldr r1, =__data_end
  ldr r2, =__data_load
1:
  cmp r0, r1
  bhs 2f
  ldr r3, [r2], #4
  str r3, [r0], #4
  b 1b
2:
  /* zero .bss */
  ldr r0, =__bss_start
  ldr r1, =__bss_end
  movs r3, #0
3:
  cmp r0, r1
  bhs 4f
  str r3, [r0], #4
  b 3b
4:
  /* paint the stack (below the current frame) with 0xDEADBEEF for the high-water mark */
  ldr r0, =__stack_limit
  mov r1, sp
  sub r1, r1, #64
  ldr r3, =0xDEADBEEF
5:
  cmp r0, r1
  bhs 6f
  str r3, [r0], #4
  b 5b
6:
  bl main
  bl semihost_exit
7:
  b 7b
  .size Reset_Handler, . - Reset_Handler

  .thumb_func
  .global Fault_Handler
  .type Fault_Handler, %function
Fault_Handler:
  ldr r0, =fault_msg
  bl semihost_write0
  movs r0, #99
  bl semihost_exit
8:
  b 8b
  .size Fault_Handler, . - Fault_Handler

  .section .rodata
fault_msg:
  .asciz "PIL: processor fault\n"
