/* mps2_an386.ld -- linker script for qemu-system-arm -M mps2-an386 (Cortex-M4F).
 *
 * Memory map as QEMU 7.2 shows it (monitor `info mtree -f`):
 *   0x00000000 - 0x003fffff  mps.ssram1  (4 MiB; aliased at 0x00400000) -> code, vectors
 *   0x20000000 - 0x203fffff  mps.ssram23 (4 MiB; aliased at 0x20400000) -> data, heap, stack
 * Both are RAM in QEMU; QEMU's ELF loader places .data's load image at its LMA in "FLASH"
 * and the reset handler copies it, as on a part with real flash.
 */
MEMORY
{
    FLASH (rx)  : ORIGIN = 0x00000000, LENGTH = 4M
    RAM   (rwx) : ORIGIN = 0x20000000, LENGTH = 4M
}

ENTRY(Reset_Handler)

STACK_SIZE = 256K;   /* reserved at the top of RAM; the heap (newlib's printf) grows up to it */

SECTIONS
{
    .isr_vector ORIGIN(FLASH) :
    {
        KEEP(*(.isr_vector))
    } > FLASH

    .text :
    {
        *(.text .text.*)
        *(.rodata .rodata.*)
        KEEP(*(.init))
        KEEP(*(.fini))
        . = ALIGN(4);
    } > FLASH

    .ARM.extab : { *(.ARM.extab* .gnu.linkonce.armextab.*) } > FLASH
    .ARM.exidx :
    {
        __exidx_start = .;
        *(.ARM.exidx* .gnu.linkonce.armexidx.*)
        __exidx_end = .;
    } > FLASH

    .preinit_array : { PROVIDE_HIDDEN(__preinit_array_start = .); KEEP(*(.preinit_array*)); PROVIDE_HIDDEN(__preinit_array_end = .); } > FLASH
    .init_array : { PROVIDE_HIDDEN(__init_array_start = .); KEEP(*(SORT(.init_array.*))); KEEP(*(.init_array*)); PROVIDE_HIDDEN(__init_array_end = .); } > FLASH
    .fini_array : { PROVIDE_HIDDEN(__fini_array_start = .); KEEP(*(SORT(.fini_array.*))); KEEP(*(.fini_array*)); PROVIDE_HIDDEN(__fini_array_end = .); } > FLASH

    .data : ALIGN(4)
    {
        _sdata = .;
        *(.data .data.*)
        . = ALIGN(4);
        _edata = .;
    } > RAM AT > FLASH
    _sidata = LOADADDR(.data);

    .bss (NOLOAD) : ALIGN(4)
    {
        _sbss = .;
        *(.bss .bss.*)
        *(COMMON)
        . = ALIGN(4);
        _ebss = .;
    } > RAM

    . = ALIGN(8);
    end = .;            /* start of newlib's heap (_sbrk) */
    __end__ = .;

    _estack = ORIGIN(RAM) + LENGTH(RAM);
    _stack_limit = _estack - STACK_SIZE;
    ASSERT(end <= _stack_limit, "RAM overflow: .data + .bss reach the stack reserve")
}
