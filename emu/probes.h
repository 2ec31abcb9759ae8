/*
 * probes.h -- cycle probes for benchmarks, through GPIOR0.
 *
 * GPIOR0 (I/O 0x1E, data 0x3E on the ATmega328P and ATmega2560) is a
 * general-purpose register no peripheral uses, and one OUT instruction
 * (1 cycle) writes it, so firmware can mark code regions at almost no
 * cost: writing (id << 1) | 1 starts probe `id` (0..127), writing id << 1
 * ends it. The report gives count, min, median and max of the durations
 * in CPU cycles (the median of an even count is the lower middle one).
 * An end without a start is ignored; a start while open restarts. The first
 * start of any probe also opens the board's count of the cycles the CPU
 * sleeps (board.c, the report's "idle").
 */
#ifndef PROBES_H
#define PROBES_H

#include <stddef.h>
#include <stdint.h>
#include <sim_avr.h>

#define PROBES_MAX 128
#define PROBE_GPIOR0 0x3E	/* data address on both MCUs */

typedef struct probe_t {
	uint32_t *d;		/* durations, cycles */
	size_t n, cap;
	avr_cycle_count_t start;
	int open;
} probe_t;

typedef struct probes_t {
	avr_t *avr;
	probe_t p[PROBES_MAX];
	/* the cycle of the first probe start since the emulator started (the program's own
	   start-up comes before it): where the board's idle count begins */
	avr_cycle_count_t first_start;
	int started;
} probes_t;

void probes_attach(probes_t *pr, avr_t *avr);
void probes_avr_reset(probes_t *pr);
/* 0 if the probe never completed; sorts its durations */
int probe_stats(probe_t *p, uint64_t *min, uint64_t *median, uint64_t *max);
void probes_free(probes_t *pr);

#endif
