# fixahrs firmware build: avr-g++ -Os for the Uno (ATmega328P) and the Mega (ATmega2560).
#   make BOARD=uno | make BOARD=mega2560 | make all-boards
# Output: ../build/<board>/fixahrs.{elf,hex} and a flash/RAM line from size.py.
BOARD ?= uno
MCU_uno := atmega328p
MCU_mega2560 := atmega2560
# Flash below the bootloader: Optiboot's 512 bytes on the Uno, the Mega's 8 KB stk500v2
# section. The link fails rather than overwrite a bootloader.
APP_FLASH_uno := 32256
APP_FLASH_mega2560 := 253952
MCU := $(MCU_$(BOARD))
ifeq ($(MCU),)
$(error BOARD must be uno or mega2560)
endif

F_CPU := 16000000UL
BUILD := ../build/$(BOARD)
CXX := avr-g++
OBJCOPY := avr-objcopy

SRCS := $(wildcard core/*.cpp) $(wildcard drivers/*.cpp) $(wildcard hal/avr/*.cpp) \
        $(wildcard app/*.cpp)
# The AVR assembly of the filter's per-sample kernels (core/avr/ahrs_fx_avr.S), of the
# TWI interrupt's fast path (hal/avr/twi_isr.S), of the data-ready interrupt and the start
# of a sample's read (hal/avr/drdy_isr.S) and of the UART's transmit interrupt
# (hal/avr/uart_isr.S).
ASM_SRCS := $(wildcard core/avr/*.S) $(wildcard hal/avr/*.S)
OBJS := $(SRCS:%.cpp=$(BUILD)/obj/%.o) $(ASM_SRCS:%.S=$(BUILD)/obj/%.o)
DEPS := $(OBJS:.o=.d)

# The same flags are in platformio.ini (build_flags); keep the two in step.
CXXFLAGS := -mmcu=$(MCU) -DF_CPU=$(F_CPU) -Os -std=gnu++11 -I. \
            -Wall -Wextra -Werror \
            -ffunction-sections -fdata-sections -fno-exceptions -fno-rtti \
            -fno-threadsafe-statics -MMD -MP $(CXXFLAGS_EXTRA)
# -mrelax turns calls into the shorter rcall where they reach. -mcall-prologues shares the
# register save/restore code (about 2 KB less flash) at a few cycles per call; the
# per-sample filter is assembly (core/avr), which it does not touch (the image is the same
# byte for byte with the C++ filter's file built without it, as it once was). -flto lets
# the linker's last compile inline across files (the Uno image is 800 B smaller and a
# 100 Hz sample ~500 cycles cheaper); the link repeats -Os for it.
CXXFLAGS += -mrelax -mcall-prologues -fdeclone-ctor-dtor -flto
LDFLAGS := -mmcu=$(MCU) -Os -flto -Wl,--gc-sections -mrelax \
           -Wl,--defsym,__TEXT_REGION_LENGTH__=$(APP_FLASH_$(BOARD)) $(LDFLAGS_EXTRA)

.PHONY: all all-boards clean size
all: $(BUILD)/fixahrs.hex size

all-boards:
	$(MAKE) BOARD=uno
	$(MAKE) BOARD=mega2560

# Objects depend on the flags too: a changed flag rebuilds everything.
FLAGS_STAMP := $(BUILD)/flags.txt
$(shell mkdir -p $(BUILD) && echo '$(CXXFLAGS)' | cmp -s - $(FLAGS_STAMP) || \
        echo '$(CXXFLAGS)' > $(FLAGS_STAMP))

$(BUILD)/obj/%.o: %.cpp $(FLAGS_STAMP)
	@mkdir -p $(dir $@)
	$(CXX) $(CXXFLAGS) -c $< -o $@

$(BUILD)/obj/%.o: %.S $(FLAGS_STAMP)
	@mkdir -p $(dir $@)
	$(CXX) -mmcu=$(MCU) -mrelax -I. -MMD -MP -c $< -o $@

$(BUILD)/fixahrs.elf: $(OBJS)
	$(CXX) $(LDFLAGS) $^ -o $@

$(BUILD)/fixahrs.hex: $(BUILD)/fixahrs.elf
	$(OBJCOPY) -O ihex -R .eeprom $< $@

size: $(BUILD)/fixahrs.elf
	@python3 ../tools/avr_size.py --mcu $(MCU) --app-flash $(APP_FLASH_$(BOARD)) $<

clean:
	rm -rf $(BUILD)

-include $(DEPS)
