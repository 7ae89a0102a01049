/* QEMU netduinoplus2 (STM32F405): 1 MiB flash, 128 KiB RAM (+64 KiB CCM, unused). QEMU's flash
   interface is a stub, so the QEMU board keeps settings in RAM. */
MEMORY
{
  FLASH (rx) : ORIGIN = 0x08000000, LENGTH = 1024K
  RAM (rwx)  : ORIGIN = 0x20000000, LENGTH = 128K
}
_stack_size = 8K;
INCLUDE sections.ld
