// Reset handler and vector table for the STM32F4 (Cortex-M4F). The FPU is switched on before any
// code that might use a floating-point register runs; .data is copied from flash and .bss zeroed
// before the C++ constructors and main().
#include <cstdint>

#include "rams/registers/stm32f4.hpp"

extern "C" {
extern uint32_t _sidata, _sdata, _edata, _sbss, _ebss, _estack;
extern void (*__init_array_start[])();
extern void (*__init_array_end[])();
void rams_call_main();  // syscalls.c: C may call main(), ISO C++ may not

void Reset_Handler();
void Default_Handler();
void NMI_Handler() __attribute__((weak, alias("Default_Handler")));
void HardFault_Handler() __attribute__((weak, alias("Default_Handler")));
void MemManage_Handler() __attribute__((weak, alias("Default_Handler")));
void BusFault_Handler() __attribute__((weak, alias("Default_Handler")));
void UsageFault_Handler() __attribute__((weak, alias("Default_Handler")));
void SVC_Handler() __attribute__((weak, alias("Default_Handler")));
void PendSV_Handler() __attribute__((weak, alias("Default_Handler")));
void SysTick_Handler() __attribute__((weak, alias("Default_Handler")));
void EXTI0_IRQHandler() __attribute__((weak, alias("Default_Handler")));
void EXTI1_IRQHandler() __attribute__((weak, alias("Default_Handler")));
void USART1_IRQHandler() __attribute__((weak, alias("Default_Handler")));
void OTG_FS_IRQHandler() __attribute__((weak, alias("Default_Handler")));
}

namespace {
constexpr unsigned kExternalInterrupts = 86;  // F411: 86 (F405: 82; the extra entries are unused there)
using Handler = void (*)();

struct VectorTable {
  uint32_t* initial_stack;
  Handler core[15];
  Handler external[kExternalInterrupts];
};

constexpr VectorTable makeTable() {
  VectorTable table{&_estack,
                    {Reset_Handler, NMI_Handler, HardFault_Handler, MemManage_Handler, BusFault_Handler,
                     UsageFault_Handler, nullptr, nullptr, nullptr, nullptr, SVC_Handler, nullptr, nullptr,
                     PendSV_Handler, SysTick_Handler},
                    {}};
  for (auto& entry : table.external) entry = Default_Handler;
  // Positions as in RM0383 table 37 (the F405's are the same): EXTI0 6, EXTI1 7, USART1 37, OTG_FS 67.
  table.external[rams::registers::exti::irq_exti0] = EXTI0_IRQHandler;
  table.external[rams::registers::exti::irq_exti1] = EXTI1_IRQHandler;
  table.external[rams::registers::usart::irq_usart1] = USART1_IRQHandler;
  table.external[67] = OTG_FS_IRQHandler;
  return table;
}
}  // namespace

__attribute__((section(".isr_vector"), used)) const VectorTable g_vector_table = makeTable();

extern "C" __attribute__((noreturn)) void Reset_Handler() {
  // CP10/CP11 full access, then barriers so that the next instruction sees the FPU enabled.
  rams::registers::scb::cpacr() = rams::registers::scb::cpacr() | rams::registers::scb::cpacr_cp10_cp11_full;
  asm volatile("dsb\n isb" ::: "memory");
  for (uint32_t *source = &_sidata, *destination = &_sdata; destination < &_edata;) *destination++ = *source++;
  for (uint32_t* destination = &_sbss; destination < &_ebss;) *destination++ = 0;
  for (auto* constructor = __init_array_start; constructor < __init_array_end; ++constructor) (*constructor)();
  rams_call_main();
  for (;;) asm volatile("wfi");
}

// An unexpected interrupt or a fault: stop here; the independent watchdog resets the chip.
extern "C" void Default_Handler() {
  for (;;) asm volatile("nop");
}
