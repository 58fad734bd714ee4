/* QEMU's mps2-an386 (Cortex-M4F): 4 MiB SSRAM1 at 0x0 holds the image (it plays the flash),
   4 MiB SSRAM2/3 at 0x2000_0000 is the RAM. The lengths below are those of a typical small
   Cortex-M4F part (STM32F411: 512 KiB flash, 128 KiB RAM), so that the link fails where that part
   would be too small. The stack starts at the top of RAM and grows down towards .bss. */
MEMORY
{
  FLASH : ORIGIN = 0x00000000, LENGTH = 512K
  RAM   : ORIGIN = 0x20000000, LENGTH = 128K
}

/* The embedded sensor log gets its own flash section, so that `.text` + `.rodata` measure the
   code and its constants alone. */
SECTIONS
{
  .ecompass_log : ALIGN(4)
  {
    KEEP(*(.ecompass_log .ecompass_log.*));
    . = ALIGN(4);
  } > FLASH
} INSERT AFTER .rodata;
