# firmware/Makefile - builds and tests the hapticd ring sketch without the
# Arduino IDE, from Debian packages only:
#   gcc-avr avr-libc binutils-avr   the firmware (make, make ide-check)
#   arduino-core-avr                the Arduino-core build check (make ide-check)
#   g++ make                        the host test (make host-test)
#   libsimavr-dev simavr            the simulator harness (make harness)
#
#   make             build/hapticd_ring.elf and .hex, then flash and RAM use
#   make host-test   the wire codec against the golden frames of ipc-types
#   make harness     build/harness, the simulated ring (see README.md)
#   make ide-check   the sketch built as the Arduino IDE builds it, with the core
#   make clean

SKETCH := hapticd_ring
SRC := $(SKETCH)
BUILD := build
MCU := atmega2560
F_CPU := 16000000UL

AVR_CXX := avr-g++
AVR_CC := avr-gcc
AVR_AR := avr-ar
AVR_OBJCOPY := avr-objcopy
AVR_SIZE := avr-size
HOST_CXX ?= g++

WARNINGS := -Wall -Wextra -Werror
AVR_BASE := -mmcu=$(MCU) -Os -g -ffunction-sections -fdata-sections
AVR_CXXBASE := $(AVR_BASE) -std=gnu++11 -fno-exceptions -fno-threadsafe-statics
AVR_CXXFLAGS := $(AVR_CXXBASE) -DF_CPU=$(F_CPU) $(WARNINGS)
AVR_LDFLAGS := -mmcu=$(MCU) -Wl,--gc-sections

FW_CPP := $(wildcard $(SRC)/*.cpp)
FW_HDR := $(wildcard $(SRC)/*.h)
FW_OBJ := $(patsubst $(SRC)/%.cpp,$(BUILD)/avr/%.o,$(FW_CPP)) $(BUILD)/avr/$(SKETCH).ino.o
ELF := $(BUILD)/$(SKETCH).elf
HEX := $(BUILD)/$(SKETCH).hex

GOLDEN := ../ipc-types/tests/golden
HOST_CXXFLAGS := -std=c++11 -O2 -g -pedantic $(WARNINGS)

SIMAVR_INCLUDE ?= /usr/include/simavr
HARNESS_SRC := $(wildcard harness/*.cpp)
HARNESS_HDR := $(wildcard harness/*.h)

ARDUINO_AVR ?= /usr/share/arduino/hardware/arduino/avr
ARDUINO_CORE := $(ARDUINO_AVR)/cores/arduino
ARDUINO_VARIANT := $(ARDUINO_AVR)/variants/mega
IDE_DEFS := -DF_CPU=16000000L -DARDUINO=10807 -DARDUINO_AVR_MEGA2560 -DARDUINO_ARCH_AVR
IDE_INC := -I$(ARDUINO_CORE) -I$(ARDUINO_VARIANT)
IDE := $(BUILD)/ide
IDE_ELF := $(IDE)/$(SKETCH).elf
CORE_SRC := $(wildcard $(ARDUINO_CORE)/*.c $(ARDUINO_CORE)/*.cpp $(ARDUINO_CORE)/*.S)
CORE_OBJ := $(patsubst $(ARDUINO_CORE)/%,$(IDE)/core/%.o,$(CORE_SRC))

.PHONY: all size host-test harness ide-check clean

all: $(ELF) $(HEX) size

size: $(ELF)
	@$(AVR_SIZE) --mcu=$(MCU) -C $(ELF)

$(BUILD)/avr/%.o: $(SRC)/%.cpp $(FW_HDR) | $(BUILD)/avr
	$(AVR_CXX) $(AVR_CXXFLAGS) -c $< -o $@

# The .ino is C++; the IDE adds `#include <Arduino.h>` first, which this build
# (and the sketch) does not need.
$(BUILD)/avr/$(SKETCH).ino.o: $(SRC)/$(SKETCH).ino $(FW_HDR) | $(BUILD)/avr
	$(AVR_CXX) $(AVR_CXXFLAGS) -x c++ -c $< -o $@

$(ELF): $(FW_OBJ)
	$(AVR_CXX) $(AVR_LDFLAGS) $^ -o $@

$(HEX): $(ELF)
	$(AVR_OBJCOPY) -O ihex -R .eeprom $< $@

host-test: $(BUILD)/host_test
	$(BUILD)/host_test $(GOLDEN)

$(BUILD)/host_test: test/host_test.cpp $(SRC)/wire_codec.cpp $(SRC)/sensors.cpp $(FW_HDR) | $(BUILD)
	$(HOST_CXX) $(HOST_CXXFLAGS) -I$(SRC) test/host_test.cpp $(SRC)/wire_codec.cpp $(SRC)/sensors.cpp -o $@

# The harness encodes its host commands with the firmware's own codec.
harness: $(BUILD)/harness

$(BUILD)/harness: $(HARNESS_SRC) $(HARNESS_HDR) $(SRC)/wire_codec.cpp $(SRC)/wire_codec.h | $(BUILD)
	$(HOST_CXX) -std=c++17 -O2 -g $(WARNINGS) -I$(SIMAVR_INCLUDE) -I$(SRC) \
		$(HARNESS_SRC) $(SRC)/wire_codec.cpp -o $@ -lsimavr -lutil

# As the Arduino IDE (1.8, board "Arduino Mega or Mega 2560") builds the
# sketch: the .ino with Arduino.h in front, every .cpp beside it, against the
# Arduino core and its main(). Proves the sketch still builds there.
ide-check: $(IDE_ELF)
	@$(AVR_SIZE) --mcu=$(MCU) -C $(IDE_ELF)

$(IDE)/$(SKETCH).ino.cpp: $(SRC)/$(SKETCH).ino | $(IDE)
	{ echo '#include <Arduino.h>'; echo '#line 1 "$(SKETCH).ino"'; cat $<; } > $@

$(IDE)/%.o: $(SRC)/%.cpp $(FW_HDR) | $(IDE)
	$(AVR_CXX) $(AVR_CXXBASE) $(IDE_DEFS) $(IDE_INC) $(WARNINGS) -c $< -o $@

$(IDE)/$(SKETCH).ino.o: $(IDE)/$(SKETCH).ino.cpp $(FW_HDR)
	$(AVR_CXX) $(AVR_CXXBASE) $(IDE_DEFS) $(IDE_INC) -I$(SRC) $(WARNINGS) -c $< -o $@

$(IDE)/core/%.c.o: $(ARDUINO_CORE)/%.c | $(IDE)/core
	$(AVR_CC) $(AVR_BASE) $(IDE_DEFS) $(IDE_INC) -std=gnu11 -w -c $< -o $@

# The core's WString.cpp needs DECIMAL_DIG, which Debian's gcc-avr 5.4 <float.h>
# gives C only (the IDE's own avr-gcc 7.3 gives C++ too). The sketch uses no
# String; the linker drops it either way.
$(IDE)/core/%.cpp.o: $(ARDUINO_CORE)/%.cpp | $(IDE)/core
	$(AVR_CXX) $(AVR_CXXBASE) $(IDE_DEFS) $(IDE_INC) -DDECIMAL_DIG=__DECIMAL_DIG__ -w -c $< -o $@

$(IDE)/core/%.S.o: $(ARDUINO_CORE)/%.S | $(IDE)/core
	$(AVR_CC) $(AVR_BASE) $(IDE_DEFS) $(IDE_INC) -x assembler-with-cpp -c $< -o $@

$(IDE)/core.a: $(CORE_OBJ)
	rm -f $@
	$(AVR_AR) rcs $@ $^

$(IDE_ELF): $(patsubst $(SRC)/%.cpp,$(IDE)/%.o,$(FW_CPP)) $(IDE)/$(SKETCH).ino.o $(IDE)/core.a
	$(AVR_CC) $(AVR_LDFLAGS) $(filter %.o,$^) $(IDE)/core.a -lm -o $@

$(BUILD) $(BUILD)/avr $(IDE) $(IDE)/core:
	mkdir -p $@

clean:
	rm -rf $(BUILD)
