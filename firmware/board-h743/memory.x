/* STM32H743ZI (NUCLEO-H743ZI2), RM0433 §2.3.2 "Memory map and register boundary addresses":
 *   0x0800_0000  Flash, 2 MiB (bank 1 + bank 2): vector table, code, rodata — the weights image
 *   0x2000_0000  DTCM, 128 KiB: .data, .bss and the stack (cortex-m-rt puts the stack at the top
 *                of RAM); zero-wait-state for the core, not reachable by DMA — the hot state
 *   0x2400_0000  AXI SRAM (D1), 480 KiB: `.axisram` — the policy's buffers, the depth link's
 *                receive buffer and the UDP socket's (the f32 student's 124 KiB of buffers do
 *                not fit DTCM beside the stack)
 *   0x2407_8000  AXI SRAM, its last 32 KiB: `.ethram` — the Ethernet DMA's descriptors and
 *                buffers, which the MPU makes non-cacheable (the D-cache is on)
 *   0x3000_0000  SRAM1..3 (D2), 288 KiB: free (DMA buffers of a depth link)
 *   0x3800_0000  SRAM4 (D3), 64 KiB: free
 * ITCM (0x0000_0000, 64 KiB) is not used. scripts/board-check.sh checks from the ELF that every
 * section lands in the region meant for it and that each region's use stays in its budget. */
MEMORY
{
  FLASH   : ORIGIN = 0x08000000, LENGTH = 2M
  RAM     : ORIGIN = 0x20000000, LENGTH = 128K
  AXISRAM : ORIGIN = 0x24000000, LENGTH = 480K
  ETHRAM  : ORIGIN = 0x24078000, LENGTH = 32K
  SRAM123 : ORIGIN = 0x30000000, LENGTH = 288K
  SRAM4   : ORIGIN = 0x38000000, LENGTH = 64K
}

SECTIONS
{
  /* Not loaded and not zeroed by the start-up code: `Region::take` zeroes its buffer. After
   * `.got`, so that cortex-m-rt's `_stack_end` (the end of DTCM's sections) is computed first. */
  .axisram (NOLOAD) : ALIGN(8)
  {
    *(.axisram .axisram.*);
    . = ALIGN(8);
  } > AXISRAM

  /* Not cached (the MPU region of `board::mpu_ethram`), not zeroed: the DMA ring is written
   * before use. */
  .ethram (NOLOAD) : ALIGN(32)
  {
    *(.ethram .ethram.*);
    . = ALIGN(32);
  } > ETHRAM
}
INSERT AFTER .got;
