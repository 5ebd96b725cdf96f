/* startup.c -- vector table and reset handler for a Cortex-M4F under QEMU (mps2-an386).
 *
 * Link with mps2_an386.ld, -nostartfiles and newlib's --specs=rdimon.specs (printf and exit
 * over semihosting).  The reset handler enables the FPU before any floating-point
 * instruction can run, copies .data from its load address, zeroes .bss, opens the
 * semihosting handles, runs the init arrays, calls main and passes its result to exit()
 * (QEMU's exit status with -semihosting-config enable=on,target=native).  A fault ends the
 * run with exit status 100 + the exception number, so a crash can never look like success.
 */
#include <stdint.h>
#include <stdlib.h>

#include "cortexm.h"

extern uint32_t _sidata, _sdata, _edata, _sbss, _ebss;

int main(void);
void initialise_monitor_handles(void); /* librdimon */
void __libc_init_array(void);          /* newlib: .preinit_array, _init, .init_array */

void Reset_Handler(void);
void Fault_Handler(void);
void SysTick_Handler(void);

#define SCB_CPACR (*(volatile uint32_t *)0xE000ED88u)
#define SCB_ICSR (*(volatile uint32_t *)0xE000ED04u)
#define SYST_CSR (*(volatile uint32_t *)0xE000E010u)
#define SYST_RVR (*(volatile uint32_t *)0xE000E014u)
#define SYST_CVR (*(volatile uint32_t *)0xE000E018u)
#define SYST_RELOAD 0x00FFFFFFu

static volatile uint32_t systick_wraps;

void Reset_Handler(void)
{
    volatile uint32_t *src, *dst;
    /* CP10 and CP11 full access (bits 20-23), then barriers so that the next instruction
     * sees the FPU enabled.  Nothing above this line may touch a floating-point register. */
    SCB_CPACR |= 0xFu << 20;
    __asm__ volatile("dsb\n\tisb" ::: "memory");
    /* volatile pointers: keep these loops from becoming memcpy/memset calls */
    for (src = &_sidata, dst = &_sdata; dst < &_edata;) {
        *dst++ = *src++;
    }
    for (dst = &_sbss; dst < &_ebss;) {
        *dst++ = 0u;
    }
    initialise_monitor_handles();
    __libc_init_array();
    exit(main());
}

void Fault_Handler(void)
{
    /* exception number from ICSR.VECTACTIVE: 2 NMI, 3 HardFault, 4 MemManage, ... */
    _Exit(100 + (int)(SCB_ICSR & 0x1FFu));
}

/* -nostartfiles drops crti.o/crtn.o; newlib's exit() still calls _fini (no C++ here). */
void _init(void);
void _fini(void);
void _init(void) {}
void _fini(void) {}

void SysTick_Handler(void)
{
    systick_wraps = systick_wraps + 1u;
}

void cm_ticks_start(void)
{
    SYST_CSR = 0u;
    systick_wraps = 0u;
    SYST_RVR = SYST_RELOAD;
    SYST_CVR = 0u;               /* any write clears the counter (reloads on the next tick) */
    SYST_CSR = 0x7u;             /* ENABLE | TICKINT | CLKSOURCE = CPU clock */
}

uint64_t cm_ticks(void)
{
    uint32_t w0, w1, cvr;
    do {
        w0 = systick_wraps;
        cvr = SYST_CVR;
        w1 = systick_wraps;
    } while (w0 != w1);
    /* A wrap between the CVR read and the interrupt being taken (PRIMASK set) is not
     * corrected; callers measure with interrupts enabled. */
    return (uint64_t)w0 * (SYST_RELOAD + 1u) + (SYST_RELOAD - cvr);
}

static void two_instruction_loop(uint32_t n)
{
    /* n >= 1 passes of: subs (1) + bne (1) */
    __asm__ volatile("1:\n\tsubs %0, %0, #1\n\tbne 1b" : "+r"(n) : : "cc");
}

void cm_calibrate(uint32_t iterations, uint64_t *ticks, uint64_t *instructions)
{
    uint64_t a, b, c, d;
    a = cm_ticks();
    two_instruction_loop(1u);
    b = cm_ticks();
    c = cm_ticks();
    two_instruction_loop(iterations);
    d = cm_ticks();
    *ticks = (d - c) - (b - a);
    *instructions = 2u * (uint64_t)(iterations - 1u);
}

uintptr_t cm_sp(void)
{
    uintptr_t sp;
    __asm__ volatile("mov %0, sp" : "=r"(sp));
    return sp;
}

void cm_irq_off(void)
{
    __asm__ volatile("cpsid i" ::: "memory");
}

void cm_irq_on(void)
{
    __asm__ volatile("cpsie i" ::: "memory");
}

/* Cortex-M4 vector table: initial SP, then the 15 system exceptions; no device IRQs used.
 * A union, so that the stack address needs no object-to-function pointer conversion. */
typedef union {
    void (*handler)(void);
    const void *address;
} cm_vector;

__attribute__((section(".isr_vector"), used)) const cm_vector cm_vectors[16] = {
    {.address = &_estack},          /* 0: initial main stack pointer */
    {.handler = Reset_Handler},     /* 1 */
    {.handler = Fault_Handler},     /* 2 NMI */
    {.handler = Fault_Handler},     /* 3 HardFault */
    {.handler = Fault_Handler},     /* 4 MemManage */
    {.handler = Fault_Handler},     /* 5 BusFault */
    {.handler = Fault_Handler},     /* 6 UsageFault */
    {.address = 0}, {.address = 0}, {.address = 0}, {.address = 0}, /* 7-10 reserved */
    {.handler = Fault_Handler},     /* 11 SVCall */
    {.handler = Fault_Handler},     /* 12 DebugMonitor */
    {.address = 0},                 /* 13 reserved */
    {.handler = Fault_Handler},     /* 14 PendSV */
    {.handler = SysTick_Handler},   /* 15 SysTick */
};
