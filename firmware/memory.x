/* QEMU mps2-an386 (Cortex-M4F) and mps2-an500 (Cortex-M7) share this map (qemu hw/arm/mps2.c):
 *   0x00000000..0x003fffff  ZBT SSRAM1, 4 MB: code, vector table, rodata (the "flash"; QEMU loads
 *                           the ELF there with -kernel)
 *   0x20000000..0x203fffff  ZBT SSRAM2&3, 4 MB: data, bss, stack
 * The AN386's 16 KB block RAM at 0x01000000 and the PSRAM (0x21000000 on AN386, 0x60000000 on
 * AN500) differ between the two images and are not used, so one ELF runs on both.
 * The budget the firmware must fit (flash <= 2 MB, RAM <= 512 KB) is checked by
 * scripts/firmware.sh, not here, so that a too-large build still runs and reports its size. */
MEMORY
{
  FLASH : ORIGIN = 0x00000000, LENGTH = 4M
  RAM   : ORIGIN = 0x20000000, LENGTH = 4M
}
