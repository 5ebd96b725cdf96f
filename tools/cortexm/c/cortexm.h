/* cortexm.h -- bare-metal support for the Cortex-M4F firmware under QEMU (mps2-an386).
 *
 * startup.c provides the vector table, the reset handler (FPU on, .data copied, .bss zeroed,
 * semihosting opened, main, exit) and a SysTick-based counter.  Under
 * `qemu-system-arm -icount shift=10` the virtual clock advances 2^10 ns per executed
 * instruction and SysTick runs from the 25 MHz CPU clock, so it ticks 1024 / 40 = 25.6 times
 * per instruction: cm_ticks() differences count INSTRUCTIONS exactly (not cycles; the DWT
 * cycle counter is not emulated, and QEMU models no pipeline, wait states or FPU latency).
 * cm_calibrate() measures the ratio on a loop of known length.
 */
#ifndef CORTEXM_H
#define CORTEXM_H

#include <stdint.h>

/* Start SysTick (24-bit down counter, CPU clock, wrap interrupt counted in software). */
void cm_ticks_start(void);

/* Ticks since cm_ticks_start(), 64-bit (wraps counted by the SysTick handler). */
uint64_t cm_ticks(void);

/* Ticks taken by `iterations` passes of a two-instruction loop (subs; bne), minus the
 * same measurement with one pass: (ticks, instructions) of the difference, for the ratio. */
void cm_calibrate(uint32_t iterations, uint64_t *ticks, uint64_t *instructions);

/* Current stack pointer. */
uintptr_t cm_sp(void);

/* Mask / unmask interrupts (PRIMASK), e.g. around a stack-painting measurement. */
void cm_irq_off(void);
void cm_irq_on(void);

/* Linker-script symbols: lowest address the stack may grow to (end of .bss + heap reserve),
 * and the initial stack pointer. */
extern uint32_t _stack_limit;
extern uint32_t _estack;

#endif /* CORTEXM_H */
