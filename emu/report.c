/* report.c -- see report.h */
#include "report.h"

static void num_or_null(FILE *f, int have, double v)
{
	if (have)
		fprintf(f, "%.9f", v);
	else
		fputs("null", f);
}

static void json_string(FILE *f, const char *s)
{
	fputc('"', f);
	for (; *s; s++) {
		if (*s == '"' || *s == '\\')
			fprintf(f, "\\%c", *s);
		else if ((unsigned char)*s < 0x20)
			fprintf(f, "\\u%04x", *s);
		else
			fputc(*s, f);
	}
	fputc('"', f);
}

static void write_faults(FILE *f, const faults_t *faults)
{
	fputs("  \"faults\": [", f);
	for (int i = 0; i < faults->n; i++) {
		const fault_t *x = &faults->f[i];

		fprintf(f, "%s\n    {\"fault\": ", i ? "," : "");
		json_string(f, x->spec);
		fputs(", \"effective_s\": ", f);
		num_or_null(f, x->effective, x->effective_s);
		fputs(", \"cleared_s\": ", f);
		num_or_null(f, x->cleared, x->cleared_s);
		fputc('}', f);
	}
	fputs(faults->n ? "\n  ],\n" : "],\n", f);
}

static void write_probes(FILE *f, probes_t *pr)
{
	int first = 1;

	fputs("  \"probes\": {", f);
	for (int i = 0; i < PROBES_MAX; i++) {
		uint64_t lo, med, hi;

		if (!probe_stats(&pr->p[i], &lo, &med, &hi))
			continue;
		fprintf(f, "%s\n    \"%d\": {\"count\": %zu, \"min\": %llu, \"median\": %llu, "
			"\"max\": %llu}", first ? "" : ",", i, pr->p[i].n,
			(unsigned long long)lo, (unsigned long long)med, (unsigned long long)hi);
		first = 0;
	}
	fputs(first ? "},\n" : "\n  },\n", f);
}

static void write_pty(FILE *f, const board_t *b)
{
	const pty_link_t *p = &b->pty;

	if (!b->has_pty) {
		fputs("  \"pty\": null,\n", f);
		return;
	}
	fputs("  \"pty\": {\"path\": ", f);
	json_string(f, p->slave);
	fprintf(f, ", \"opens\": %llu, \"tx_dropped\": %llu, \"holds\": %llu, "
		"\"hold_s\": %.6f},\n", (unsigned long long)p->opens,
		(unsigned long long)p->tx_dropped, (unsigned long long)p->holds, p->hold_s);
}

void report_write(FILE *f, board_t *b)
{
	avr_t *avr = b->avr;
	double emulated_s = (double)avr->cycle / avr->frequency;
	double mhz = b->wall_s > 0 ? (double)avr->cycle / b->wall_s / 1e6 : 0;

	fputs("{\n", f);
	fprintf(f, "  \"mcu\": \"%s\",\n", b->wiring->mcu);
	fprintf(f, "  \"emulated_s\": %.9f,\n", emulated_s);
	fprintf(f, "  \"wall_s\": %.6f,\n", b->wall_s);
	fprintf(f, "  \"cycles\": %llu,\n", (unsigned long long)avr->cycle);
	fprintf(f, "  \"emulated_mhz\": %.3f,\n", mhz);
	fprintf(f, "  \"crashed\": %s,\n", b->crashed ? "true" : "false");
	fprintf(f, "  \"halted\": %s,\n", b->halted ? "true" : "false");
	fputs("  \"ended_by\": ", f);
	json_string(f, b->ended_by ? b->ended_by : "seconds");
	fputs(",\n", f);
	fprintf(f, "  \"avr_resets\": %llu,\n", (unsigned long long)b->avr_resets);
	fprintf(f, "  \"dtr_resets\": %llu,\n", (unsigned long long)b->dtr_resets);
	fprintf(f, "  \"mpu_samples\": %llu,\n", (unsigned long long)b->mpu.samples);
	fprintf(f, "  \"mag_samples\": %llu,\n", (unsigned long long)b->ak.samples);
	fprintf(f, "  \"twi_bytes\": %llu,\n", (unsigned long long)b->bus.bytes);
	fprintf(f, "  \"uart_bytes\": %llu,\n", (unsigned long long)b->uart.tx_bytes);
	fprintf(f, "  \"uart_rx_bytes\": %llu,\n", (unsigned long long)b->uart.rx_bytes);
	write_pty(f, b);
	write_faults(f, &b->faults);
	write_probes(f, &b->probes);
	/* the CPU's time asleep, from the first probe start on (null without one) */
	if (b->probes.started)
		fprintf(f, "  \"idle\": {\"from_cycle\": %llu, \"cycles\": %llu, "
			"\"sleep_cycles\": %llu},\n",
			(unsigned long long)b->probes.first_start,
			(unsigned long long)(avr->cycle - b->probes.first_start),
			(unsigned long long)b->sleep_cycles);
	else
		fputs("  \"idle\": null,\n", f);
	fputs("  \"mpu_regs\": [", f);
	for (int i = 0; i < MPU_N_REGS; i++)
		fprintf(f, "%s%d", i ? ", " : "", b->mpu.regs[i]);
	fputs("],\n  \"ak_regs\": [", f);
	for (int i = 0; i < AK_N_REGS; i++)
		fprintf(f, "%s%d", i ? ", " : "", ak8963_report_reg(&b->ak, (uint8_t)i));
	fputs("]\n}\n", f);
}
