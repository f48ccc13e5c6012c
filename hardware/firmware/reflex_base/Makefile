# arduino-mk build of the sketch (called by ../Makefile). Debian's AVR core needs
# DECIMAL_DIG defined before Arduino.mk is included.
BOARD_TAG    = uno
ARDUINO_LIBS =
MONITOR_PORT ?= /dev/ttyACM0
CPPFLAGS     = -DDECIMAL_DIG=17
include /usr/share/arduino/Arduino.mk
