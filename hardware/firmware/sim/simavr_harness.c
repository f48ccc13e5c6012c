/*
 * simavr harness for the reflex-base firmware: runs the real ELF on a simulated ATmega328P
 * (16 MHz) in real time, exposes UART0 as a pty, and models what the UNO's pins are wired to:
 *
 *   - the steering motor (H-bridge B: EN pin 6, IN1 pin 8, IN2 pin 9) turns the rear wheels at
 *     STEER_RATE_DEG_S while enabled; the wheels stop mechanically at +-MAX_STEER_DEG;
 *   - the limit switches (pins 2 left, 3 right) close (LOW) at full lock;
 *   - the IR centre sensor (A0) reads LOW while |angle| <= MARK_HALF_WIDTH_DEG;
 *   - the drive motor (H-bridge A: PWM pin 5 = OC0B, IN1 pin 4, IN2 pin 7) is reported as a
 *     duty in -1 .. 1.
 *
 * Usage: simavr_harness FIRMWARE.elf [--ir-broken] [--start-angle DEG]
 * Prints "PTY /dev/pts/N" once the UART is up, then every 20 ms of simulated time
 *   "STATE t=S drive=D steer_deg=A steer_motor=M left=L right=R centre=C"
 * on stdout. --ir-broken never shows the centre mark (to test the homing timeout).
 */
#define _GNU_SOURCE
#include <math.h>
#include <signal.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>
#include <unistd.h>

#include "avr_ioport.h"
#include "sim_avr.h"
#include "sim_elf.h"
#include "uart_pty.h"

#define STEER_RATE_DEG_S 40.0
#define MAX_STEER_DEG 30.0
#define MARK_HALF_WIDTH_DEG 0.25
#define F_CPU_HZ 16000000UL
#define MODEL_STEP_CYCLES (F_CPU_HZ / 2000) /* 0.5 ms */
#define REPORT_EVERY_S 0.02

/* ATmega328P data-space addresses */
#define REG_PORTB 0x25
#define REG_PORTC 0x28
#define REG_PORTD 0x2B
#define REG_TCCR0A 0x44
#define REG_OCR0B 0x48
#define COM0B1 5

static volatile sig_atomic_t stop_requested = 0;
static void on_signal(int sig) { (void)sig; stop_requested = 1; }

/* Drive input pins from outside: simavr re-applies the pull-ups on every PORT write unless
 * the pins are declared external, so declare them and raise their IRQs. */
static void drive_inputs(avr_t *avr, char port, uint8_t mask, uint8_t value) {
	avr_ioport_external_t ext = {.name = port, .mask = mask, .value = value};
	avr_ioctl(avr, AVR_IOCTL_IOPORT_SET_EXTERNAL(port), &ext);
	for (int bit = 0; bit < 8; bit++)
		if (mask & (1 << bit))
			avr_raise_irq(avr_io_getirq(avr, AVR_IOCTL_IOPORT_GETIRQ(port), bit), (value >> bit) & 1);
}

static double wall_now(void) {
	struct timespec ts;
	clock_gettime(CLOCK_MONOTONIC, &ts);
	return ts.tv_sec + ts.tv_nsec * 1e-9;
}

int main(int argc, char **argv) {
	if (argc < 2) {
		fprintf(stderr, "usage: %s FIRMWARE.elf [--ir-broken] [--start-angle DEG]\n", argv[0]);
		return 2;
	}
	int ir_broken = 0;
	double angle = 0.0;
	for (int i = 2; i < argc; i++) {
		if (!strcmp(argv[i], "--ir-broken")) ir_broken = 1;
		else if (!strcmp(argv[i], "--start-angle") && i + 1 < argc) angle = atof(argv[++i]);
		else {
			fprintf(stderr, "unknown argument %s\n", argv[i]);
			return 2;
		}
	}
	elf_firmware_t fw;
	memset(&fw, 0, sizeof(fw));
	if (elf_read_firmware(argv[1], &fw) != 0) {
		fprintf(stderr, "%s: cannot read the ELF\n", argv[1]);
		return 1;
	}
	avr_t *avr = avr_make_mcu_by_name("atmega328p");
	if (!avr) {
		fprintf(stderr, "simavr has no atmega328p\n");
		return 1;
	}
	avr_init(avr);
	avr->frequency = F_CPU_HZ;
	avr_load_firmware(avr, &fw);
	avr->log = 0;

	uart_pty_t pty;
	uart_pty_init(avr, &pty);
	uart_pty_connect(&pty, '0');
	printf("PTY %s\n", pty.port[0].slavename);
	fflush(stdout);
	signal(SIGTERM, on_signal);
	signal(SIGINT, on_signal);

	double t0_wall = wall_now();
	uint64_t next_model = MODEL_STEP_CYCLES;
	double last_report = -1.0;
	int last_left = -1, last_right = -1, last_centre = -1;
	int state = cpu_Running;
	while (!stop_requested && state != cpu_Done && state != cpu_Crashed) {
		state = avr_run(avr);
		if (avr->cycle < next_model) continue;
		next_model += MODEL_STEP_CYCLES;
		double t = (double)avr->cycle / F_CPU_HZ;
		double dt = (double)MODEL_STEP_CYCLES / F_CPU_HZ;

		uint8_t portb = avr->data[REG_PORTB], portd = avr->data[REG_PORTD];
		int steer_en = (portd >> 6) & 1;
		int steer_in1 = portb & 1, steer_in2 = (portb >> 1) & 1;
		int motor = steer_en ? (steer_in1 && !steer_in2 ? 1 : (steer_in2 && !steer_in1 ? -1 : 0)) : 0;
		angle += motor * STEER_RATE_DEG_S * dt;
		if (angle > MAX_STEER_DEG) angle = MAX_STEER_DEG;
		if (angle < -MAX_STEER_DEG) angle = -MAX_STEER_DEG;

		int left = angle >= MAX_STEER_DEG - 1e-9;
		int right = angle <= -MAX_STEER_DEG + 1e-9;
		int centre = !ir_broken && fabs(angle) <= MARK_HALF_WIDTH_DEG;
		/* switches and sensor pull the pins LOW when active */
		if (left != last_left || right != last_right)
			drive_inputs(avr, 'D', (1 << 2) | (1 << 3), (left ? 0 : 1 << 2) | (right ? 0 : 1 << 3));
		if (centre != last_centre) drive_inputs(avr, 'C', 1, centre ? 0 : 1);
		last_left = left, last_right = right, last_centre = centre;

		int in1 = (portd >> 4) & 1, in2 = (portd >> 7) & 1;
		double duty;
		if (avr->data[REG_TCCR0A] & (1 << COM0B1)) duty = avr->data[REG_OCR0B] / 255.0;
		else duty = (portd >> 5) & 1;
		double drive = in1 && !in2 ? duty : (in2 && !in1 ? -duty : 0.0);

		if (t - last_report >= REPORT_EVERY_S) {
			last_report = t;
			printf("STATE wall=%.3f t=%.3f drive=%.4f steer_deg=%.3f steer_motor=%d left=%d right=%d centre=%d\n",
			       wall_now() - t0_wall, t, drive, angle, motor, left, right, centre);
			fflush(stdout);
		}
		/* real time: the firmware's watchdog and the host's timeouts share one clock */
		double ahead = t - (wall_now() - t0_wall);
		if (ahead > 0.002) usleep((useconds_t)(ahead * 1e6));
	}
	/* no uart_pty_stop(): joining the pty thread blocks while a client holds the pty open;
	 * the kernel releases the pty when the process exits */
	fflush(stdout);
	_exit(state == cpu_Crashed ? 1 : 0);
}
