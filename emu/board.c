/* board.c -- see board.h */
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include <avr_extint.h>
#include <sim_elf.h>

#include "board.h"
#include "eeprom_image.h"
#include "ihex.h"
#include "trace.h"

/* boot sections: ATmega328P datasheet table 26-7, ATmega2560 table 29-13 (words) */
static const board_wiring_t wirings[] = {
	{ "atmega328p", "uno", 'C', 4, 5, 'D', 2, { 256, 512, 1024, 2048 } },
	{ "atmega2560", "mega", 'D', 1, 0, 'E', 4, { 512, 1024, 2048, 4096 } },
};

/* MCUSR: I/O 0x34, data 0x54 on both; EXTRF bit 1 */
#define MCUSR_DATA	0x54
#define MCUSR_EXTRF	0x02
/* how often --pty-idle is looked at */
#define IDLE_CHECK_US	10000

volatile sig_atomic_t board_stop_signal;

static int ak_on_bus(void *param)
{
	return mpu9250_bypass(param);
}

/* the input may be a pipe about to block: let readers of our outputs catch up */
static void flush_outputs(void *param)
{
	board_t *b = param;

	uart_io_flush(&b->uart);
	if (b->log.f)
		fflush(b->log.f);
}

/* ---- faults ----------------------------------------------------------- */

static void bus_event(void *param, int event)
{
	board_t *b = param;
	double t = emu_time_s(b->avr);
	uint64_t t_ns = emu_cycles_to_ns(b->avr, b->avr->cycle);

	if (event == I2C_BUS_EV_STUCK) {
		model_log_event(&b->log, t_ns, MODEL_EV_BUS_STUCK);
		if (b->stuck_fault >= 0)
			fault_took_effect(&b->faults.f[b->stuck_fault], t);
	} else if (event == I2C_BUS_EV_RELEASED) {
		model_log_event(&b->log, t_ns, MODEL_EV_BUS_RELEASED);
		if (b->stuck_fault >= 0)
			fault_cleared(&b->faults.f[b->stuck_fault], t);
		b->stuck_fault = -1;
	}
}

static avr_cycle_count_t fault_tick(avr_t *avr, avr_cycle_count_t when, void *param)
{
	board_fault_ctx_t *ctx = param;
	board_t *b = ctx->board;
	fault_t *f = &b->faults.f[ctx->index];
	double due_s = (double)emu_timer_fired(&b->fault_timer[ctx->index]) / avr->frequency;

	(void)when;
	if (f->kind == FAULT_RESET) {
		/* a brown-out of the sensor package: both dies start over */
		mpu9250_reset(&b->mpu, MODEL_EV_INJECTED_RESET);
		ak8963_reset(&b->ak, 0);
		fault_took_effect(f, due_s);
		fault_cleared(f, due_s);
	} else if (f->kind == FAULT_AK_LOST) {
		b->ak.absent = 1;
		fault_took_effect(f, due_s);
	} else if (f->kind == FAULT_STUCK && !b->bus.stuck && !b->bus.stuck_armed) {
		b->stuck_fault = ctx->index;
		i2c_bus_arm_stuck(&b->bus);
	}
	return 0;
}

static void setup_faults(board_t *b)
{
	b->stuck_fault = -1;
	for (int i = 0; i < b->faults.n; i++) {
		fault_t *f = &b->faults.f[i];

		b->fault_ctx[i].board = b;
		b->fault_ctx[i].index = i;
		emu_timer_init(&b->fault_timer[i], b->avr, fault_tick, &b->fault_ctx[i]);
		switch (f->kind) {
		case FAULT_MPU_ABSENT:
			b->mpu.absent = 1;
			fault_took_effect(f, 0);
			break;
		case FAULT_AK_ABSENT:
			b->ak.absent = 1;
			fault_took_effect(f, 0);
			break;
		case FAULT_WHOAMI:
			fault_took_effect(f, 0);
			break;
		case FAULT_STUCK:
		case FAULT_RESET:
		case FAULT_AK_LOST:
			emu_timer_at(&b->fault_timer[i], emu_s_to_cycles(b->avr, f->at_s));
			break;
		}
	}
}

/* ---- AVR reset -------------------------------------------------------- */

static avr_cycle_count_t post_reset(avr_t *avr, avr_cycle_count_t when, void *param)
{
	board_t *b = param;

	(void)avr;
	(void)when;
	emu_timer_fired(&b->post_reset_timer);
	/* the stock modules' reset ran after ours and may have scribbled */
	twi_master_sync(&b->twi);
	b->mpu.pin_level = -1;
	mpu9250_avr_reset(&b->mpu);
	return 0;
}

static void board_avr_reset(avr_io_t *io)
{
	board_t *b = (board_t *)((char *)io - offsetof(board_t, io));

	/* avr_reset() has emptied simavr's cycle timer pool */
	b->avr_resets++;
	if (b->opt->trace)
		emu_trace(b->avr, "board", "AVR reset");
	twi_master_avr_reset(&b->twi);
	i2c_pins_avr_reset(&b->pins);
	mpu9250_avr_reset(&b->mpu);
	ak8963_avr_reset(&b->ak);
	uart_io_avr_reset(&b->uart);
	pacing_avr_reset(&b->pacing);
	probes_avr_reset(&b->probes);
	emu_timer_rearm(&b->stop_timer);
	emu_timer_rearm(&b->idle_timer);
	for (int i = 0; i < b->faults.n; i++)
		emu_timer_rearm(&b->fault_timer[i]);
	emu_timer_in(&b->post_reset_timer, 1);
}

/* ---- life cycle ------------------------------------------------------- */

/* simavr's warnings too with --trace; errors always */
static int log_warnings;

static void logger(avr_t *avr, const int level, const char *fmt, va_list ap)
{
	(void)avr;
	/* ELF loading chatter is LOG_OUTPUT: stdout belongs to the report */
	if (level != LOG_ERROR && !(level == LOG_WARNING && log_warnings))
		return;
	fputs("simavr: ", stderr);
	vfprintf(stderr, fmt, ap);
}

static avr_cycle_count_t stop_tick(avr_t *avr, avr_cycle_count_t when, void *param)
{
	board_t *b = param;

	(void)avr;
	(void)when;
	emu_timer_fired(&b->stop_timer);
	b->stop = 1;
	b->ended_by = "seconds";
	return 0;
}

/* ---- the pty: DTR, holds, idle ---------------------------------------- */

static void pty_opened(void *param)
{
	board_t *b = param;

	b->dtr_pending = 1;
}

static void pty_held(void *param, double wall_s)
{
	board_t *b = param;

	pacing_hold(&b->pacing, wall_s);
	if (b->opt->trace)
		emu_trace(b->avr, "pty", "waited %.3f s for the host to read", wall_s);
}

static void pty_wait(void *param, double s)
{
	pty_link_wait(param, s);
}

static avr_cycle_count_t idle_tick(avr_t *avr, avr_cycle_count_t when, void *param)
{
	board_t *b = param;
	avr_cycle_count_t due = emu_timer_fired(&b->idle_timer);

	(void)when;
	if (pty_link_idle_s(&b->pty) >= b->opt->pty_idle_s) {
		b->stop = 1;
		b->ended_by = "pty-idle";
		return 0;
	}
	emu_timer_at(&b->idle_timer, due + (avr_cycle_count_t)avr->frequency / 1000000 * IDLE_CHECK_US);
	return 0;
}

/*
 * The reset pulse DTR gives through the auto-reset capacitor: an external
 * reset. simavr's avr_reset() clears the I/O registers, MCUSR with them;
 * the flags a real chip keeps until software clears them are put back,
 * with EXTRF.
 */
static void dtr_reset(board_t *b)
{
	avr_t *avr = b->avr;
	uint8_t mcusr = avr->data[MCUSR_DATA];

	b->dtr_pending = 0;
	b->dtr_resets++;
	if (b->opt->trace)
		emu_trace(avr, "board", "DTR: external reset");
	avr_reset(avr);
	avr->data[MCUSR_DATA] = mcusr | MCUSR_EXTRF;
}

/* ---- flash ------------------------------------------------------------- */

/*
 * The bootloader goes into the boot section that holds it (BOOTRST: the
 * reset vector is its start). Loaded into a scratch image first so that
 * nothing outside the boot section is touched.
 */
static int load_bootloader(board_t *b, uint32_t app_bytes, char *err, size_t errlen)
{
	avr_t *avr = b->avr;
	uint32_t flash = avr->flashend + 1;
	uint8_t *image = malloc(flash);
	ihex_span_t span;
	int i;

	if (!image) {
		snprintf(err, errlen, "out of memory");
		return -1;
	}
	memset(image, 0xFF, flash);
	if (ihex_load(b->opt->bootloader, image, flash, &span, err, errlen)) {
		free(image);
		return -1;
	}
	for (i = 0; i < 4; i++)
		if (span.lo >= flash - 2u * b->wiring->boot_words[i])
			break;
	if (i == 4) {
		snprintf(err, errlen, "the bootloader %s starts at 0x%X, below the %s's largest "
			"boot section (0x%X)", b->opt->bootloader, span.lo, b->wiring->mcu,
			flash - 2u * b->wiring->boot_words[3]);
		free(image);
		return -1;
	}
	b->boot_start = flash - 2u * b->wiring->boot_words[i];
	b->boot_bytes = span.bytes;
	if (app_bytes > b->boot_start) {
		snprintf(err, errlen, "the application (%u bytes) runs into the boot section "
			"at 0x%X", app_bytes, b->boot_start);
		free(image);
		return -1;
	}
	memcpy(avr->flash + b->boot_start, image + b->boot_start, flash - b->boot_start);
	free(image);
	/* BOOTRST programmed (0), BOOTSZ1:0 = 3 - i: high fuse bits 2..0 */
	avr->fuse[AVR_FUSE_HIGH] = (uint8_t)((avr->fuse[AVR_FUSE_HIGH] & ~0x07) | ((3 - i) << 1));
	avr->reset_pc = b->boot_start;
	avr->pc = b->boot_start;
	/* simavr flags jumps past the loaded code; a bootloader writes code anywhere */
	avr->codeend = avr->flashend;
	return 0;
}

int board_create(board_t *b, const emu_options_t *opt, char *err, size_t errlen)
{
	static elf_firmware_t fw;
	avr_t *avr;

	memset(b, 0, sizeof(*b));
	b->opt = opt;
	b->faults = opt->faults;
	for (size_t i = 0; i < sizeof(wirings) / sizeof(wirings[0]); i++)
		if (!strcmp(opt->mcu, wirings[i].mcu))
			b->wiring = &wirings[i];
	if (!b->wiring) {
		snprintf(err, errlen, "unsupported --mcu %s (atmega328p or atmega2560)", opt->mcu);
		return -1;
	}

	log_warnings = opt->trace;
	avr_global_logger_set(logger);
	memset(&fw, 0, sizeof(fw));
	if (opt->elf) {
		if (elf_read_firmware(opt->elf, &fw) != 0 || !fw.flashsize) {
			snprintf(err, errlen, "cannot load ELF %s", opt->elf);
			return -1;
		}
		if (fw.mmcu[0] && strcmp(fw.mmcu, opt->mcu))
			fprintf(stderr, "fixahrs-emu: warning: ELF is for %s, running on %s\n",
				fw.mmcu, opt->mcu);
	}
	avr = avr_make_mcu_by_name(opt->mcu);
	if (!avr) {
		snprintf(err, errlen, "simavr does not know %s", opt->mcu);
		return -1;
	}
	avr_init(avr);
	b->avr = avr;
	if (opt->elf)
		avr_load_firmware(avr, &fw);
	if (opt->bootloader && load_bootloader(b, fw.flashsize, err, errlen))
		return -1;
	avr->frequency = BOARD_F_CPU;
	if (opt->eeprom && eeprom_image_load(avr, opt->eeprom, err, errlen))
		return -1;

	/* models and their inputs */
	if (sensor_feed_open(&b->feed, opt->input, opt->rows_timing, err, errlen))
		return -1;
	b->feed.before_read = flush_outputs;
	b->feed.before_read_param = b;
	if (model_log_open(&b->log, opt->model_log)) {
		snprintf(err, errlen, "cannot create %s", opt->model_log);
		return -1;
	}
	if (opt->profile) {
		b->prof_words = (avr->flashend + 1) / 2;
		b->prof = calloc(b->prof_words, sizeof(*b->prof));
		b->prof_out = fopen(opt->profile, "w");
		if (!b->prof || !b->prof_out) {
			snprintf(err, errlen, "cannot create %s", opt->profile);
			return -1;
		}
	}
	uint8_t whoami = MPU_WHO_AM_I_VALUE;
	for (int i = 0; i < b->faults.n; i++)
		if (b->faults.f[i].kind == FAULT_WHOAMI)
			whoami = b->faults.f[i].value;
	mpu9250_init(&b->mpu, MPU9250_I2C_ADDR | opt->ad0, whoami, &b->feed, &b->log,
		opt->rows_timing);
	b->mpu.clock_ppm = opt->mpu_clock_ppm;
	ak8963_init(&b->ak, opt->asa, &b->feed, &b->log, ak_on_bus, &b->mpu);

	/* wiring */
	i2c_bus_init(&b->bus, avr);
	b->bus.on_event = bus_event;
	b->bus.event_param = b;
	if (twi_master_attach(&b->twi, avr, &b->bus)) {
		snprintf(err, errlen, "%s has no TWI module", opt->mcu);
		return -1;
	}
	if (i2c_pins_attach(&b->pins, avr, &b->bus, b->wiring->twi_port,
			b->wiring->sda_bit, b->wiring->scl_bit)) {
		snprintf(err, errlen, "no port %c", b->wiring->twi_port);
		return -1;
	}
	/*
	 * simavr's "strict" level triggering polls an INTn pin every cycle for
	 * as long as it is low, whatever EICRA says: an active-high MPU INT
	 * idling low (or the Mega's SCL/SDA, which are INT0/INT1, held low
	 * during a bus recovery) would cost most of the run time. Without it
	 * a low-level INTn fires on the falling edge only, which edge-
	 * triggered firmware never notices.
	 */
	for (uint8_t i = 0; i < EXTINT_COUNT; i++)
		avr_extint_set_strict_lvl_trig(avr, i, 0);
	if (mpu9250_attach(&b->mpu, avr, &b->bus, b->wiring->int_port, b->wiring->int_bit)) {
		snprintf(err, errlen, "no pin P%c%d", b->wiring->int_port, b->wiring->int_bit);
		return -1;
	}
	ak8963_attach(&b->ak, avr, &b->bus);
	probes_attach(&b->probes, avr);
	if (opt->pty) {
		if (pty_link_open(&b->pty, opt->pty_link, err, errlen))
			return -1;
		b->has_pty = 1;
		b->pty.abort = &board_stop_signal;
	}
	if (uart_io_attach(&b->uart, avr, opt->uart_out, opt->uart_in,
			b->has_pty ? &b->pty : NULL, err, errlen))
		return -1;
	b->uart.on_open = pty_opened;
	b->uart.on_hold = pty_held;
	b->uart.param = b;
	pacing_attach(&b->pacing, avr, opt->realtime);
	if (b->has_pty) {
		b->pacing.wait = pty_wait;
		b->pacing.wait_param = &b->pty;
		b->pacing.tick_us = PTY_SERVICE_US;
	}

	b->bus.trace = b->twi.trace = b->pins.trace = opt->trace;
	b->mpu.trace = b->ak.trace = opt->trace;

	b->io.kind = "fixahrs-board";
	b->io.reset = board_avr_reset;
	avr_register_io(avr, &b->io);
	emu_timer_init(&b->post_reset_timer, avr, post_reset, b);
	emu_timer_init(&b->stop_timer, avr, stop_tick, b);
	emu_timer_init(&b->idle_timer, avr, idle_tick, b);
	setup_faults(b);
	if (opt->trace && b->boot_start)
		emu_trace(avr, "board", "bootloader: %u bytes, reset vector 0x%X", b->boot_bytes,
			b->boot_start);
	if (b->has_pty) {
		/* the host's cue: the port exists from now on */
		fprintf(stderr, "pty: %s\n", b->pty.slave);
		fflush(stderr);
	}
	return 0;
}

void board_run(board_t *b)
{
	avr_t *avr = b->avr;

	if (b->opt->seconds > 0)
		emu_timer_at(&b->stop_timer, emu_s_to_cycles(avr, b->opt->seconds));
	if (b->has_pty && b->opt->pty_idle_s > 0)
		emu_timer_in(&b->idle_timer, (avr_cycle_count_t)avr->frequency / 1000000 * IDLE_CHECK_US);
	pacing_start(&b->pacing);

	while (!b->stop) {
		avr_cycle_count_t c0 = avr->cycle;
		avr_flashaddr_t pc0 = avr->pc;
		int asleep = avr->state == cpu_Sleeping;
		int state = avr_run(avr);

		if (b->probes.started) {
			/* simavr adds the time asleep in the step that runs SLEEP, and in
			   each step that starts asleep */
			if (asleep || state == cpu_Sleeping)
				b->sleep_cycles += avr->cycle - c0;
			else if (b->prof)
				b->prof[(pc0 / 2) % b->prof_words] += avr->cycle - c0;
		}

		if (state == cpu_Crashed) {
			b->crashed = 1;
			b->ended_by = "crashed";
			break;
		}
		if (state == cpu_Done) {
			/* simavr: sleeping with interrupts off, nothing can wake it */
			b->halted = 1;
			b->ended_by = "halted";
			break;
		}
		if (b->dtr_pending)
			dtr_reset(b);
		if (board_stop_signal) {
			b->ended_by = "signal";
			break;
		}
	}
	b->wall_s = pacing_wall_s(&b->pacing);
	if (b->prof_out) {
		/* byte address and cycles of every instruction that ran, one per line */
		for (uint32_t i = 0; i < b->prof_words; i++)
			if (b->prof[i])
				fprintf(b->prof_out, "0x%05x %llu\n", (unsigned)(2 * i),
					(unsigned long long)b->prof[i]);
		fclose(b->prof_out);
		b->prof_out = NULL;
	}
}

int board_save_eeprom(board_t *b, char *err, size_t errlen)
{
	if (!b->opt->eeprom)
		return 0;
	return eeprom_image_save(b->avr, b->opt->eeprom, err, errlen);
}

void board_destroy(board_t *b)
{
	uart_io_close(&b->uart);
	if (b->has_pty)
		pty_link_close(&b->pty);
	model_log_close(&b->log);
	sensor_feed_close(&b->feed);
	probes_free(&b->probes);
	if (b->prof_out)
		fclose(b->prof_out);
	free(b->prof);
}
