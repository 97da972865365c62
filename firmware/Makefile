# Build firmware/terresoro with plain avr-gcc and Debian's Arduino core (no IDE):
#   apt-get install --no-install-recommends gcc-avr avr-libc arduino-core-avr
#   make -C firmware            -> firmware/build/terresoro.elf and .hex
#   make -C firmware BUILD=/tmp/x
#   make -C firmware LIMBS=3 BUILD=build3   -> the three-limb robot's board (default 4)
# Flash a real Uno with e.g. avrdude -p m328p -c arduino -P /dev/ttyACM0 -U flash:w:build/terresoro.hex
ARDUINO ?= /usr/share/arduino/hardware/arduino/avr
CORE := $(ARDUINO)/cores/arduino
VARIANT := $(ARDUINO)/variants/standard
BUILD ?= build
MCU ?= atmega328p
F_CPU ?= 16000000L
CC := avr-gcc
CXX := avr-g++
OBJCOPY := avr-objcopy

# gcc-avr 5.4 lacks DECIMAL_DIG, which Debian's core uses: give it the compiler's own.
DEFS := -mmcu=$(MCU) -DF_CPU=$(F_CPU) -DARDUINO=10807 -DARDUINO_AVR_UNO -DARDUINO_ARCH_AVR \
        -DDECIMAL_DIG=__DECIMAL_DIG__
# Limbs of the robot (the sketch's TERRESORO_LIMBS); unset: the sketch's default, 4. Use a
# BUILD folder per count: objects of another count are not rebuilt.
LIMBS ?=
SKETCH_DEFS := $(if $(LIMBS),-DTERRESORO_LIMBS=$(LIMBS))
OPT := -Os -flto -ffunction-sections -fdata-sections
INC := -I$(CORE) -I$(VARIANT)
CFLAGS := $(DEFS) $(OPT) $(INC) -std=gnu11
CXXFLAGS := $(DEFS) $(OPT) $(INC) -std=gnu++11 -fno-exceptions -fno-threadsafe-statics -Wall -Wextra
LDFLAGS := -mmcu=$(MCU) -Os -flto -fuse-linker-plugin -Wl,--gc-sections

CORE_C := $(wildcard $(CORE)/*.c)
CORE_CPP := $(wildcard $(CORE)/*.cpp)
CORE_S := $(wildcard $(CORE)/*.S)
CORE_OBJ := $(patsubst $(CORE)/%,$(BUILD)/core/%.o,$(CORE_C) $(CORE_CPP) $(CORE_S))

.PHONY: all clean size
all: $(BUILD)/terresoro.hex

$(BUILD)/core/%.c.o: $(CORE)/%.c
	@mkdir -p $(dir $@)
	$(CC) $(CFLAGS) -c $< -o $@

$(BUILD)/core/%.cpp.o: $(CORE)/%.cpp
	@mkdir -p $(dir $@)
	$(CXX) $(filter-out -Wall -Wextra,$(CXXFLAGS)) -c $< -o $@

$(BUILD)/core/%.S.o: $(CORE)/%.S
	@mkdir -p $(dir $@)
	$(CC) $(DEFS) $(INC) -x assembler-with-cpp -c $< -o $@

$(BUILD)/terresoro.o: terresoro/terresoro.ino
	@mkdir -p $(dir $@)
	$(CXX) $(CXXFLAGS) $(SKETCH_DEFS) -x c++ -c $< -o $@

$(BUILD)/terresoro.elf: $(BUILD)/terresoro.o $(CORE_OBJ)
	$(CC) $(LDFLAGS) -o $@ $^ -lm

$(BUILD)/terresoro.hex: $(BUILD)/terresoro.elf
	$(OBJCOPY) -O ihex -R .eeprom $< $@

size: $(BUILD)/terresoro.elf
	avr-size $<

clean:
	rm -rf $(BUILD)
