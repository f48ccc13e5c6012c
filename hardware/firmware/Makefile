# Build the reflex-base firmware for the Arduino UNO with Debian's arduino-mk:
#   make -C hardware/firmware            -> build/reflex_base.elf and .hex
#   make -C hardware/firmware harness    -> build/simavr_harness (runs the ELF in simavr)
#   make -C hardware/firmware upload     -> flash a UNO on MONITOR_PORT (default /dev/ttyACM0)
# Needs: apt-get install arduino-mk gcc-avr avr-libc arduino-core-avr
#        (harness: libsimavr-dev libsimavrparts1 libelf-dev)
FIRMWARE_DIR := $(dir $(abspath $(lastword $(MAKEFILE_LIST))))
BUILD := $(FIRMWARE_DIR)build

.PHONY: all firmware harness upload clean

all: firmware

firmware:
	$(MAKE) -C $(FIRMWARE_DIR)reflex_base OBJDIR=$(BUILD)/uno TARGET=reflex_base
	cp $(BUILD)/uno/reflex_base.elf $(BUILD)/reflex_base.elf
	cp $(BUILD)/uno/reflex_base.hex $(BUILD)/reflex_base.hex

harness: $(BUILD)/simavr_harness

$(BUILD)/simavr_harness: $(FIRMWARE_DIR)sim/simavr_harness.c
	mkdir -p $(BUILD)
	$(CC) -O2 -Wall -Wextra -std=gnu11 -I/usr/include/simavr -I/usr/include/simavr/parts -o $@ $< -lsimavr -lsimavrparts -lelf -lpthread -lutil -lm

upload:
	$(MAKE) -C $(FIRMWARE_DIR)reflex_base OBJDIR=$(BUILD)/uno TARGET=reflex_base upload

clean:
	rm -rf $(BUILD)
