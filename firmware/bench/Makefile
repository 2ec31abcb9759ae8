# AVR benchmark and bit-exact programs for the filter core (firmware/core).
#   make BOARD=uno | make BOARD=mega2560
# Output: ../../build/bench/<board>/bench_core.elf (cycle probes, bench_core.cpp),
#         ../../build/bench/<board>/bench_float.elf (the same algorithm in float, for
#         comparison only: bench_float.cpp) and
#         ../../build/bench/<board>/bench_uart.elf (UART vector runner, bench_uart.cpp).
# Same compiler flags as the firmware (firmware/Makefile). Run: python3 run_bench.py.
BOARD ?= uno
MCU_uno := atmega328p
MCU_mega2560 := atmega2560
MCU := $(MCU_$(BOARD))
ifeq ($(MCU),)
$(error BOARD must be uno or mega2560)
endif
BUILD := ../../build/bench/$(BOARD)
CXX := avr-g++
CORE := ../core/ahrs_fx.cpp ../core/ahrs_fx_angles.cpp ../core/fx_atan.cpp ../core/fx_math.cpp \
        ../core/calibration.cpp
HDRS := $(wildcard ../core/*.h) $(wildcard ../core/avr/*.h) bench_samples.h bench_load.h
# The firmware's flags (firmware/Makefile), so the cycles measured here are the firmware's.
CXXFLAGS := -mmcu=$(MCU) -DF_CPU=16000000UL -Os -std=gnu++11 -I.. \
            -Wall -Wextra -Werror \
            -ffunction-sections -fdata-sections -fno-exceptions -fno-rtti \
            -fno-threadsafe-statics -mrelax -mcall-prologues -fdeclone-ctor-dtor -flto
LDFLAGS := -mmcu=$(MCU) -Os -flto -Wl,--gc-sections -mrelax
CORE_ASM := $(wildcard ../core/avr/*.S)
CORE_OBJS := $(CORE:../core/%.cpp=$(BUILD)/obj/core/%.o) $(CORE_ASM:../core/%.S=$(BUILD)/obj/core/%.o)

.PHONY: all clean
all: $(BUILD)/bench_core.elf $(BUILD)/bench_float.elf $(BUILD)/bench_uart.elf

$(BUILD)/obj/core/%.o: ../core/%.cpp $(HDRS) Makefile
	@mkdir -p $(dir $@)
	$(CXX) $(CXXFLAGS) -c $< -o $@

$(BUILD)/obj/core/%.o: ../core/%.S $(wildcard ../core/avr/*.h) Makefile
	@mkdir -p $(dir $@)
	$(CXX) -mmcu=$(MCU) -mrelax -I.. -c $< -o $@

$(BUILD)/obj/%.o: %.cpp $(HDRS) Makefile
	@mkdir -p $(dir $@)
	$(CXX) $(CXXFLAGS) -c $< -o $@

$(BUILD)/%.elf: $(BUILD)/obj/%.o $(CORE_OBJS)
	$(CXX) $(LDFLAGS) $^ -o $@

clean:
	rm -rf $(BUILD)

# The simavr profiler (host gcc): ../../build/bench/avr_profile
PROFILER := ../../build/bench/avr_profile
.PHONY: profiler
profiler: $(PROFILER)
$(PROFILER): avr_profile.c
	@mkdir -p $(dir $@)
	gcc -O2 -Wall -Wextra $(shell pkg-config --cflags simavr) $< -o $@ \
	    $(shell pkg-config --libs simavr) -lelf
