/* QEMU mps2-an386 (AN386, Cortex-M4): ZBT SSRAM1 at 0x0 holds the image ("flash"),
   ZBT SSRAM2/3 at 0x20000000 is data RAM. Only a small part of each is used; the sizes
   below are generous caps, the real footprint is measured by tools/mcu-check. */
MEMORY
{
  FLASH : ORIGIN = 0x00000000, LENGTH = 256K
  RAM   : ORIGIN = 0x20000000, LENGTH = 64K
}
