# Builds both boards' firmware against Debian's arduino-core-avr, the host
# unit tests, and the simavr harness that runs the firmware without a board.
#
#   make -C firmware            everything below
#   make -C firmware firmware   build/sensor_board.{elf,hex}, build/motor_board.{elf,hex}
#   make -C firmware check      build and run the host unit tests
#   make -C firmware check-sanitized   the same under AddressSanitizer and UBSan
#   make -C firmware emulator   build/board_emulator
#   make -C firmware flash-sensor PORT=/dev/ttyACM0   (needs avrdude)
#   make -C firmware flash-motor  PORT=/dev/ttyACM1
#
# Plain avr-gcc rather than arduino-mk: the two sketches and the core are
# all it takes, and nothing here depends on an IDE.

ARDUINO_DIR ?= /usr/share/arduino/hardware/arduino/avr
MCU := atmega2560
F_CPU := 16000000L
BUILD := build
PORT ?= /dev/ttyACM0

AVR_CC := avr-gcc
AVR_CXX := avr-g++
AVR_AR := avr-ar
AVR_OBJCOPY := avr-objcopy
AVR_SIZE := avr-size

CORE_DIR := $(ARDUINO_DIR)/cores/arduino
VARIANT_DIR := $(ARDUINO_DIR)/variants/mega

# Both UARTs carry whole frames: buffers large enough that a frame never has
# to wait for room (the sender checks the room and drops, never blocks).
AVR_DEFS := -mmcu=$(MCU) -DF_CPU=$(F_CPU) -DARDUINO=10807 -DARDUINO_AVR_MEGA2560 -DARDUINO_ARCH_AVR \
	-DSERIAL_TX_BUFFER_SIZE=256 -DSERIAL_RX_BUFFER_SIZE=128
AVR_FLAGS := $(AVR_DEFS) -Os -g -ffunction-sections -fdata-sections -MMD -MP \
	-I$(CORE_DIR) -I$(VARIANT_DIR)
# gcc-avr 5.4 lacks DECIMAL_DIG, which the current core's C++ headers need.
AVR_CXXFLAGS := $(AVR_FLAGS) -std=gnu++14 -fno-exceptions -fno-threadsafe-statics -DDECIMAL_DIG=__DECIMAL_DIG__
AVR_LDFLAGS := -mmcu=$(MCU) -Os -Wl,--gc-sections
SKETCH_FLAGS := -Wall -Wextra -Werror -Icommon

HOST_CXX ?= g++
HOST_CXXFLAGS := -std=c++14 -O1 -g -Wall -Wextra -Werror
# check-sanitized: the decoder must never touch memory it does not own,
# whatever arrives on the line. Not the default: GCC 12's ASan can hang at
# start on kernels with vm.mmap_rnd_bits=32 (Ubuntu 24.04 hosts, many CI runners).
SANITIZE_FLAGS := -fsanitize=address,undefined -fno-sanitize-recover=all
HOST_CC ?= gcc
SIMAVR_FLAGS := $(shell pkg-config --cflags simavr simavrparts 2>/dev/null || echo -I/usr/include/simavr -I/usr/include/simavr/parts)
SIMAVR_LIBS := $(shell pkg-config --libs simavr simavrparts 2>/dev/null || echo -lsimavr -lsimavrparts) -lelf -lpthread -lutil -lm

CORE_SOURCES := $(wildcard $(CORE_DIR)/*.c) $(wildcard $(CORE_DIR)/*.cpp) $(wildcard $(CORE_DIR)/*.S)
CORE_OBJECTS := $(patsubst $(CORE_DIR)/%,$(BUILD)/core/%.o,$(CORE_SOURCES))
COMMON_HEADERS := $(wildcard common/*.h)
HOST_TEST_SOURCES := $(wildcard tests/*.cpp)

BOARDS := sensor_board motor_board

.PHONY: all firmware check check-sanitized emulator host-tests clean flash-sensor flash-motor

all: firmware host-tests emulator

firmware: $(foreach b,$(BOARDS),$(BUILD)/$(b).elf $(BUILD)/$(b).hex)

host-tests: $(BUILD)/host_tests

emulator: $(BUILD)/board_emulator

check: $(BUILD)/host_tests
	$(BUILD)/host_tests tests/protocol_vectors.txt

check-sanitized: $(BUILD)/host_tests_sanitized
	$(BUILD)/host_tests_sanitized tests/protocol_vectors.txt

# --- Arduino core -------------------------------------------------------------

$(BUILD)/core/%.c.o: $(CORE_DIR)/%.c
	@mkdir -p $(dir $@)
	$(AVR_CC) $(AVR_FLAGS) -std=gnu11 -c $< -o $@

$(BUILD)/core/%.cpp.o: $(CORE_DIR)/%.cpp
	@mkdir -p $(dir $@)
	$(AVR_CXX) $(AVR_CXXFLAGS) -c $< -o $@

$(BUILD)/core/%.S.o: $(CORE_DIR)/%.S
	@mkdir -p $(dir $@)
	$(AVR_CC) $(AVR_FLAGS) -x assembler-with-cpp -c $< -o $@

$(BUILD)/core.a: $(CORE_OBJECTS)
	rm -f $@
	$(AVR_AR) rcs $@ $^

# --- Sketches -----------------------------------------------------------------

define sketch_rule
$(BUILD)/$(1)/sketch.o: $(1)/$(1).ino
	@mkdir -p $$(dir $$@)
	$$(AVR_CXX) $$(AVR_CXXFLAGS) $$(SKETCH_FLAGS) -x c++ -include Arduino.h -c $$< -o $$@
endef
$(foreach board,$(BOARDS),$(eval $(call sketch_rule,$(board))))

$(BUILD)/%.elf: $(BUILD)/%/sketch.o $(BUILD)/core.a
	$(AVR_CC) $(AVR_LDFLAGS) -o $@ $< $(BUILD)/core.a -lm
	$(AVR_SIZE) $@

$(BUILD)/%.hex: $(BUILD)/%.elf
	$(AVR_OBJCOPY) -O ihex -R .eeprom $< $@

# --- Host side ----------------------------------------------------------------

$(BUILD)/host_tests: $(HOST_TEST_SOURCES) $(COMMON_HEADERS) $(wildcard tests/*.h)
	@mkdir -p $(BUILD)
	$(HOST_CXX) $(HOST_CXXFLAGS) -o $@ $(HOST_TEST_SOURCES)

$(BUILD)/host_tests_sanitized: $(HOST_TEST_SOURCES) $(COMMON_HEADERS) $(wildcard tests/*.h)
	@mkdir -p $(BUILD)
	$(HOST_CXX) $(HOST_CXXFLAGS) $(SANITIZE_FLAGS) -o $@ $(HOST_TEST_SOURCES)

$(BUILD)/board_emulator: emulator/board_emulator.c
	@mkdir -p $(BUILD)
	$(HOST_CC) -std=gnu11 -O2 -g -Wall -Wextra -Werror $(SIMAVR_FLAGS) -o $@ $< $(SIMAVR_LIBS)

# --- Flashing (avrdude, Arduino Mega bootloader) --------------------------------

flash-sensor: $(BUILD)/sensor_board.hex
	avrdude -p $(MCU) -c wiring -P $(PORT) -b 115200 -D -U flash:w:$<:i

flash-motor: $(BUILD)/motor_board.hex
	avrdude -p $(MCU) -c wiring -P $(PORT) -b 115200 -D -U flash:w:$<:i

# Keep the intermediate files: the ELFs are what the emulator runs.
.SECONDARY:

clean:
	rm -rf $(BUILD)

-include $(CORE_OBJECTS:.o=.d) $(wildcard $(BUILD)/*/sketch.d)
