/*
 * options.h -- the command line of docs/emulator.md.
 */
#ifndef OPTIONS_H
#define OPTIONS_H

#include <stdint.h>

#include "faults.h"

typedef struct emu_options_t {
	const char *mcu;
	const char *elf;	/* NULL with --bootloader: a blank application */
	const char *bootloader;	/* Intel HEX, loaded at its address; reset vector there */
	const char *eeprom;	/* image loaded at start (missing: erased), written at exit */
	double seconds;		/* 0: no limit */
	const char *input;	/* NULL: default scene, "-": stdin */
	int rows_timing;	/* --timing rows */
	const char *uart_out;
	const char *uart_in;
	const char *model_log;
	int pty;		/* USART0 on a pseudo-terminal */
	const char *pty_link;	/* symlink to its slave */
	double pty_idle_s;	/* with --seconds 0: end once closed that long; 0 never */
	int realtime;
	int ad0;
	int mpu_clock_ppm;	/* --mpu-clock: the MPU-9250's sample clock, ppm off nominal */
	const char *profile;	/* --profile: cycles spent at each instruction address */
	uint8_t asa[3];
	faults_t faults;
	int trace;
} emu_options_t;

/* Returns 0; or prints the problem and usage to stderr and returns -1. */
int options_parse(emu_options_t *o, int argc, char **argv);

#endif
