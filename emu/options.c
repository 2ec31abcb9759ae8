/* options.c -- see options.h */
#include <getopt.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "ak8963_model.h"
#include "options.h"

static const char usage[] =
	"usage: fixahrs-emu --mcu atmega328p|atmega2560 [--elf FILE] [--bootloader HEX]\n"
	"                   --seconds S (0: no limit) [--eeprom FILE]\n"
	"                   [--input FILE|-] [--timing odr|rows]\n"
	"                   [--uart-out FILE] [--uart-in FILE] [--model-log FILE]\n"
	"                   [--pty] [--pty-link PATH] [--pty-idle S]\n"
	"                   [--realtime] [--ad0 0|1] [--asa X,Y,Z] [--mpu-clock PPM]\n"
	"                   [--fault SPEC]... [--profile FILE] [--trace]\n"
	"one of --elf and --bootloader at least; --pty-link implies --pty\n"
	"faults: mpu-absent, ak-absent, ak-lost@T, whoami=0xNN, stuck@T, reset@T\n"
	"see docs/emulator.md\n";

static int fail(const char *fmt, const char *arg)
{
	fprintf(stderr, "fixahrs-emu: error: ");
	fprintf(stderr, fmt, arg);
	fprintf(stderr, "\n%s", usage);
	return -1;
}

static int parse_asa(const char *s, uint8_t asa[3])
{
	char *end;

	for (int i = 0; i < 3; i++) {
		unsigned long v = strtoul(s, &end, 0);

		if (end == s || v > 0xFF || (i < 2 && *end != ',') || (i == 2 && *end))
			return -1;
		asa[i] = (uint8_t)v;
		s = end + 1;
	}
	return 0;
}

int options_parse(emu_options_t *o, int argc, char **argv)
{
	static const struct option longopts[] = {
		{ "mcu", required_argument, 0, 'm' },
		{ "elf", required_argument, 0, 'e' },
		{ "bootloader", required_argument, 0, 'b' },
		{ "eeprom", required_argument, 0, 'E' },
		{ "seconds", required_argument, 0, 's' },
		{ "input", required_argument, 0, 'i' },
		{ "timing", required_argument, 0, 'T' },
		{ "uart-out", required_argument, 0, 'o' },
		{ "uart-in", required_argument, 0, 'u' },
		{ "model-log", required_argument, 0, 'l' },
		{ "pty", no_argument, 0, 'p' },
		{ "pty-link", required_argument, 0, 'L' },
		{ "pty-idle", required_argument, 0, 'I' },
		{ "realtime", no_argument, 0, 'r' },
		{ "ad0", required_argument, 0, 'a' },
		{ "asa", required_argument, 0, 'A' },
		{ "mpu-clock", required_argument, 0, 'C' },
		{ "fault", required_argument, 0, 'f' },
		{ "profile", required_argument, 0, 'P' },
		{ "trace", no_argument, 0, 't' },
		{ "help", no_argument, 0, 'h' },
		{ 0, 0, 0, 0 },
	};
	static const uint8_t asa_default[3] = AK_DEFAULT_ASA;
	char err[160];
	char *end;
	int c;

	memset(o, 0, sizeof(*o));
	o->seconds = -1;
	memcpy(o->asa, asa_default, 3);
	opterr = 0;
	while ((c = getopt_long(argc, argv, "", longopts, NULL)) != -1) {
		switch (c) {
		case 'm': o->mcu = optarg; break;
		case 'e': o->elf = optarg; break;
		case 'b': o->bootloader = optarg; break;
		case 'E': o->eeprom = optarg; break;
		case 's':
			o->seconds = strtod(optarg, &end);
			if (end == optarg || *end || o->seconds < 0)
				return fail("bad --seconds '%s'", optarg);
			break;
		case 'i': o->input = optarg; break;
		case 'T':
			if (!strcmp(optarg, "rows"))
				o->rows_timing = 1;
			else if (strcmp(optarg, "odr"))
				return fail("bad --timing '%s' (odr or rows)", optarg);
			break;
		case 'o': o->uart_out = optarg; break;
		case 'u': o->uart_in = optarg; break;
		case 'l': o->model_log = optarg; break;
		case 'p': o->pty = 1; break;
		case 'L': o->pty = 1; o->pty_link = optarg; break;
		case 'I':
			o->pty_idle_s = strtod(optarg, &end);
			if (end == optarg || *end || o->pty_idle_s < 0)
				return fail("bad --pty-idle '%s'", optarg);
			break;
		case 'r': o->realtime = 1; break;
		case 'a':
			if (strcmp(optarg, "0") && strcmp(optarg, "1"))
				return fail("bad --ad0 '%s' (0 or 1)", optarg);
			o->ad0 = optarg[0] - '0';
			break;
		case 'A':
			if (parse_asa(optarg, o->asa))
				return fail("bad --asa '%s' (three bytes X,Y,Z)", optarg);
			break;
		case 'C': {
			long ppm = strtol(optarg, &end, 10);

			if (end == optarg || *end || ppm < -20000 || ppm > 20000)
				return fail("bad --mpu-clock '%s' (ppm, -20000 to 20000)", optarg);
			o->mpu_clock_ppm = (int)ppm;
			break;
		}
		case 'f':
			if (faults_add(&o->faults, optarg, err, sizeof(err)))
				return fail("%s", err);
			break;
		case 'P': o->profile = optarg; break;
		case 't': o->trace = 1; break;
		case 'h':
			fputs(usage, stdout);
			exit(0);
		default:
			return fail("unknown option '%s'", argv[optind - 1]);
		}
	}
	if (optind < argc)
		return fail("unexpected argument '%s'", argv[optind]);
	if (!o->mcu || (!o->elf && !o->bootloader) || o->seconds < 0)
		return fail("%s", "--mcu, --elf (or --bootloader) and --seconds are required");
	if (o->pty && o->uart_in)
		return fail("%s", "--uart-in and --pty both feed the receiver: give one");
	if (o->pty_idle_s > 0 && !o->pty)
		return fail("%s", "--pty-idle needs --pty");
	if (o->input && o->uart_in && !strcmp(o->input, "-") && !strcmp(o->uart_in, "-"))
		return fail("%s", "--input and --uart-in cannot both read stdin");
	return 0;
}
