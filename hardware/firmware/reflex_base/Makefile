# arduino-mk build of the sketch (called by ../Makefile). Debian's AVR core needs
# DECIMAL_DIG defined before Arduino.mk is included.
BOARD_TAG    = uno
ARDUINO_LIBS =
MONITOR_PORT ?= /dev/ttyACM0
CPPFLAGS     = -DDECIMAL_DIG=17
include /usr/share/arduino/Arduino.mk
# Arduino.mk defines __PROG_TYPES_COMPAT__, which makes avr-libc's PGM_P the deprecated
# prog_char and the core's Print.cpp warn on every build; nothing here needs those types
CPPFLAGS    += -U__PROG_TYPES_COMPAT__
