# rams::registers: the STM32F4 peripheral registers (RCC, GPIO, SPI, USART, TIM2, EXTI, IWDG, flash, SCB, OTG_FS)
# and semihosting, header-only, for the board layers, the startup code and the QEMU tests (cross builds only).
add_library(rams_registers INTERFACE)
add_library(rams::registers ALIAS rams_registers)
target_include_directories(rams_registers INTERFACE ${CMAKE_CURRENT_SOURCE_DIR}/include)
