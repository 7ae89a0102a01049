// Semihosting exit for test builds under QEMU (-semihosting-config enable=on,target=native).
// On a real board without a debugger the BKPT is a HardFault, so this only exists with RAMS_SEMIHOSTING.
#pragma once
#include <cstdint>

namespace rams::registers {
#ifdef RAMS_SEMIHOSTING
[[noreturn]] inline void semihostingExit(uint32_t status) {
  constexpr uint32_t kSysExitExtended = 0x20;
  constexpr uint32_t kApplicationExit = 0x20026;  // ADP_Stopped_ApplicationExit
  uint32_t block[2] = {kApplicationExit, status};
  register uint32_t r0 asm("r0") = kSysExitExtended;
  register uint32_t* r1 asm("r1") = block;
  asm volatile("bkpt 0xAB" : "+r"(r0) : "r"(r1) : "memory");
  for (;;) {
  }
}
#endif
}  // namespace rams::registers
