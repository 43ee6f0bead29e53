/* STM32F103CB (ROBOTIS OpenCM9.04): 128 KiB flash, 20 KiB RAM.
   Flashed by a probe from 0x08000000. Behind the ROBOTIS bootloader the
   application starts at 0x08003000 instead: FLASH ORIGIN = 0x08003000,
   LENGTH = 116K (see README.md). */
MEMORY
{
  FLASH : ORIGIN = 0x08000000, LENGTH = 128K
  RAM   : ORIGIN = 0x20000000, LENGTH = 20K
}
