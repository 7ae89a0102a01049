/* STM32F411CE: 512 KiB flash, 128 KiB RAM. Sectors 6 and 7 (0x08040000, 0x08060000, 128 KiB each)
   hold the two settings slots, so the image may use sectors 0-5 (384 KiB). */
MEMORY
{
  FLASH (rx) : ORIGIN = 0x08000000, LENGTH = 384K
  SETTINGS (r) : ORIGIN = 0x08040000, LENGTH = 256K
  RAM (rwx)  : ORIGIN = 0x20000000, LENGTH = 128K
}
_stack_size = 8K;
_settings_slot0 = 0x08040000;
_settings_slot1 = 0x08060000;
INCLUDE sections.ld
