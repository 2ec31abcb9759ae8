/* probes.c -- see probes.h */
#include <stdlib.h>
#include <string.h>

#include "probes.h"

static void gpior0_write(avr_t *avr, avr_io_addr_t addr, uint8_t v, void *param)
{
	probes_t *pr = param;
	probe_t *p = &pr->p[v >> 1];

	/* with a write hook the core does not store the value itself */
	avr->data[addr] = v;
	if (v & 1) {
		p->start = avr->cycle;
		p->open = 1;
		if (!pr->started) {
			pr->started = 1;
			pr->first_start = avr->cycle;
		}
		return;
	}
	if (!p->open)
		return;
	p->open = 0;
	if (p->n == p->cap) {
		size_t cap = p->cap ? 2 * p->cap : 64;
		uint32_t *d = realloc(p->d, cap * sizeof(*d));

		if (!d)
			return;
		p->d = d;
		p->cap = cap;
	}
	avr_cycle_count_t dt = avr->cycle - p->start;
	p->d[p->n++] = dt > UINT32_MAX ? UINT32_MAX : (uint32_t)dt;
}

void probes_attach(probes_t *pr, avr_t *avr)
{
	memset(pr, 0, sizeof(*pr));
	pr->avr = avr;
	avr_register_io_write(avr, PROBE_GPIOR0, gpior0_write, pr);
}

void probes_avr_reset(probes_t *pr)
{
	for (int i = 0; i < PROBES_MAX; i++)
		pr->p[i].open = 0;
}

static int cmp_u32(const void *a, const void *b)
{
	uint32_t x = *(const uint32_t *)a, y = *(const uint32_t *)b;

	return x < y ? -1 : x > y;
}

int probe_stats(probe_t *p, uint64_t *min, uint64_t *median, uint64_t *max)
{
	if (!p->n)
		return 0;
	qsort(p->d, p->n, sizeof(*p->d), cmp_u32);
	*min = p->d[0];
	*median = p->d[(p->n - 1) / 2];
	*max = p->d[p->n - 1];
	return 1;
}

void probes_free(probes_t *pr)
{
	for (int i = 0; i < PROBES_MAX; i++)
		free(pr->p[i].d);
}
