/*
 * board.h -- the emulated board: an AVR at 16 MHz wired to the models.
 *
 * Wiring (docs/emulator.md), the same as a real Uno or Mega shield:
 *
 *   signal         Uno (ATmega328P)     Mega (ATmega2560)
 *   SDA / SCL      PC4 / PC5            PD1 / PD0
 *   MPU-9250 INT   PD2 = INT0           PE4 = INT4
 *   UART           USART0               USART0
 *
 * The board owns every part, attaches them after avr_init() and the ELF
 * load, and registers one simavr IO module of its own so that an AVR reset
 * (watchdog, or DTR) re-arms the parts' cycle timers: the sensors are
 * separate chips and keep running through it.
 *
 * Flash. The application ELF at 0 (--elf), and/or a bootloader from an
 * Intel HEX file (--bootloader) in the boot section at the top of flash,
 * where the BOOTRST fuse sends the reset vector: the smallest boot section
 * (BOOTSZ) that holds the file. Without an ELF the application section is
 * blank (0xFF), as on a chip that only has its bootloader. Self-programming
 * (SPM) is simavr's: a bootloader writes the application in place.
 *
 * DTR. With --pty, a host opening the port resets the AVR (the Arduino's
 * auto-reset capacitor on DTR): an external reset, MCUSR.EXTRF set, which
 * is what makes Optiboot stay in the bootloader instead of starting the
 * application. The reset is done from the run loop, between instructions.
 */
#ifndef BOARD_H
#define BOARD_H

#include <signal.h>
#include <stddef.h>
#include <stdio.h>
#include <sim_avr.h>
#include <sim_io.h>

#include "ak8963_model.h"
#include "emu_timer.h"
#include "faults.h"
#include "i2c_bus.h"
#include "i2c_pins.h"
#include "model_log.h"
#include "mpu9250_model.h"
#include "options.h"
#include "pacing.h"
#include "probes.h"
#include "pty_link.h"
#include "sensor_feed.h"
#include "twi_master.h"
#include "uart_io.h"

#define BOARD_F_CPU 16000000u

typedef struct board_wiring_t {
	const char *mcu;
	const char *board;
	char twi_port;
	uint8_t sda_bit, scl_bit;
	char int_port;
	uint8_t int_bit;
	uint16_t boot_words[4];	/* boot section sizes, BOOTSZ = 11, 10, 01, 00 */
} board_wiring_t;

struct board_t;

typedef struct board_fault_ctx_t {
	struct board_t *board;
	int index;
} board_fault_ctx_t;

typedef struct board_t {
	const emu_options_t *opt;
	const board_wiring_t *wiring;
	avr_t *avr;

	twi_master_t twi;
	i2c_bus_t bus;
	i2c_pins_t pins;
	mpu9250_t mpu;
	ak8963_t ak;
	sensor_feed_t feed;
	model_log_t log;
	faults_t faults;
	probes_t probes;
	/* cycles the CPU spent asleep since the first probe start (probes.h) */
	avr_cycle_count_t sleep_cycles;
	/* --profile: cycles awake at each instruction (flash word) since the first probe
	   start; the time asleep is sleep_cycles */
	uint64_t *prof;
	uint32_t prof_words;
	FILE *prof_out;
	uart_io_t uart;
	pacing_t pacing;
	pty_link_t pty;
	int has_pty;

	avr_io_t io;			/* our hook into avr_reset() */
	emu_timer_t stop_timer;
	emu_timer_t post_reset_timer;
	emu_timer_t fault_timer[FAULTS_MAX];
	board_fault_ctx_t fault_ctx[FAULTS_MAX];
	emu_timer_t idle_timer;		/* --pty-idle */
	int stuck_fault;		/* index of the stuck fault in force, -1 */
	int stop;
	const char *ended_by;		/* "seconds", "halted", "crashed", "signal", "pty-idle" */
	int dtr_pending;		/* the host opened the pty: reset from the run loop */
	uint64_t avr_resets;		/* every reset after power-on: watchdog and DTR */
	uint64_t dtr_resets;
	uint32_t boot_start;		/* reset vector (byte address); 0 without a bootloader */
	uint32_t boot_bytes;
	int crashed, halted;
	double wall_s;
} board_t;

/* set by SIGINT/SIGTERM: the run ends at the next instruction */
extern volatile sig_atomic_t board_stop_signal;

/* Builds the AVR and the models. Returns 0, or -1 with a message in err. */
int board_create(board_t *b, const emu_options_t *opt, char *err, size_t errlen);
/* Runs until --seconds of emulated time (none: no limit), a signal, the
 * pty idle too long, or the core crashes or halts. */
void board_run(board_t *b);
/* Writes the --eeprom file. Returns 0, or -1 with a message in err. */
int board_save_eeprom(board_t *b, char *err, size_t errlen);
void board_destroy(board_t *b);

#endif
