# Cross builds only: the STM32F411 image and the QEMU netduinoplus2 images.
#   rams-f411.elf       the sensor board (96 MHz, SPI sensors, USB CDC-ACM link, flash settings)
#   rams-qemu.elf       QEMU, paced by TIM2 in (virtual) real time, sensors simulated
#   rams-qemu-test.elf  QEMU test build: samples back to back, algorithm cost on USART2, semihosting
#                       exit on the reboot command (never flash this one: BKPT faults without a debugger)
add_library(rams_firmware_startup OBJECT src/startup.cpp)
target_link_libraries(rams_firmware_startup PUBLIC rams::registers)
rams_project_target(rams_firmware_startup)
# The C part (calls main(), which ISO C++ may not): the project's warnings minus the C++-only one.
add_library(rams_firmware_syscalls OBJECT src/syscalls.c)
target_compile_options(rams_firmware_syscalls PRIVATE -Wall -Wextra -Wpedantic -Wshadow)
set_target_properties(rams_firmware_syscalls PROPERTIES COMPILE_WARNING_AS_ERROR ON)

set(RAMS_FIRMWARE_FLASH_BUDGET 98304 CACHE STRING "bytes of flash the F411 image may use (96 KiB)")
set(RAMS_FIRMWARE_RAM_BUDGET 49152 CACHE STRING "bytes of static RAM incl. stack the F411 image may use (48 KiB)")
find_package(Python3 REQUIRED COMPONENTS Interpreter)
set(RAMS_BUDGET_SCRIPT ${PROJECT_SOURCE_DIR}/tests/qemu/check_budget.py)

function(rams_firmware_image name)
  cmake_parse_arguments(I "" "LINKER_SCRIPT" "SOURCES;LIBS;DEFINITIONS" ${ARGN})
  add_executable(${name} ${I_SOURCES} $<TARGET_OBJECTS:rams_firmware_startup>
                         $<TARGET_OBJECTS:rams_firmware_syscalls>)
  set_target_properties(${name} PROPERTIES SUFFIX ".elf")
  target_include_directories(${name} PRIVATE ${PROJECT_SOURCE_DIR}/device/board/include)
  # One version for the hello and the USB bcdDevice, from project(VERSION).
  target_compile_definitions(${name} PRIVATE RAMS_FIRMWARE_VERSION="${PROJECT_VERSION}" ${I_DEFINITIONS})
  target_compile_options(${name} PRIVATE -O2)
  target_link_libraries(${name} PRIVATE rams::app rams::registers ${I_LIBS} m)
  target_link_options(${name} PRIVATE -T${I_LINKER_SCRIPT} -L${CMAKE_CURRENT_SOURCE_DIR}/linker
                      -Wl,-Map=$<TARGET_FILE_DIR:${name}>/${name}.map)
  set_property(TARGET ${name} APPEND PROPERTY LINK_DEPENDS ${I_LINKER_SCRIPT}
                                                          ${CMAKE_CURRENT_SOURCE_DIR}/linker/sections.ld)
  rams_project_target(${name})
  add_custom_command(TARGET ${name} POST_BUILD
    COMMAND ${CMAKE_OBJCOPY} -O binary $<TARGET_FILE:${name}> $<TARGET_FILE_DIR:${name}>/${name}.bin
    COMMAND ${Python3_EXECUTABLE} ${RAMS_BUDGET_SCRIPT} --size ${CMAKE_SIZE} --report-only $<TARGET_FILE:${name}>
    VERBATIM)
endfunction()

set(board_dir ${CMAKE_CURRENT_SOURCE_DIR}/../board)
option(RAMS_F411_USART_LINK "F411 image: the protocol on USART1 (PA9/PA10) instead of USB CDC-ACM" OFF)
rams_firmware_image(rams-f411
  LINKER_SCRIPT ${CMAKE_CURRENT_SOURCE_DIR}/linker/stm32f411.ld
  SOURCES src/main.cpp ${board_dir}/stm32f411/board.cpp ${board_dir}/stm32f411/data_ready.cpp
          ${board_dir}/stm32f411/usb_otg_fs.cpp ${board_dir}/stm32f4/usart_link.cpp
  LIBS rams::usb DEFINITIONS RAMS_SERIAL_NUMBER="RAMS-0001" $<$<BOOL:${RAMS_F411_USART_LINK}>:RAMS_F411_USART_LINK>)

# The QEMU board layer feeds simulated sensors, so it lives with the simulator (device/sim/). Outside the measured
# algorithm cost, so built for size (the images' flash budget).
set(qemu_board ${PROJECT_SOURCE_DIR}/device/sim/qemu-netduinoplus2/board.cpp)
set(qemu_sources src/main.cpp ${qemu_board} ${board_dir}/stm32f4/usart_link.cpp)
set_source_files_properties(${qemu_board} PROPERTIES COMPILE_OPTIONS -Os)
rams_firmware_image(rams-qemu
  LINKER_SCRIPT ${CMAKE_CURRENT_SOURCE_DIR}/linker/qemu-netduinoplus2.ld
  SOURCES ${qemu_sources} LIBS rams::sim_feed DEFINITIONS RAMS_SERIAL_NUMBER="RAMS-QEMU-0001")
rams_firmware_image(rams-qemu-test
  LINKER_SCRIPT ${CMAKE_CURRENT_SOURCE_DIR}/linker/qemu-netduinoplus2.ld
  SOURCES ${qemu_sources} LIBS rams::sim_feed
  DEFINITIONS RAMS_SERIAL_NUMBER="RAMS-QEMU-TEST" RAMS_FREE_RUNNING RAMS_SEMIHOSTING)
