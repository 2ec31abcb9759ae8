/* faults.c -- see faults.h */
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "faults.h"

static int parse_time(const char *s, double *t)
{
	char *end;

	*t = strtod(s, &end);
	return end != s && !*end && *t >= 0;
}

int faults_add(faults_t *faults, const char *spec, char *err, size_t errlen)
{
	fault_t *f;
	char *end;
	unsigned long v;

	if (faults->n >= FAULTS_MAX) {
		snprintf(err, errlen, "at most %d --fault options", FAULTS_MAX);
		return -1;
	}
	f = &faults->f[faults->n];
	memset(f, 0, sizeof(*f));
	snprintf(f->spec, sizeof(f->spec), "%s", spec);
	if (!strcmp(spec, "mpu-absent")) {
		f->kind = FAULT_MPU_ABSENT;
	} else if (!strcmp(spec, "ak-absent")) {
		f->kind = FAULT_AK_ABSENT;
	} else if (!strncmp(spec, "ak-lost@", 8)) {
		if (!parse_time(spec + 8, &f->at_s))
			goto bad;
		f->kind = FAULT_AK_LOST;
	} else if (!strncmp(spec, "whoami=", 7)) {
		v = strtoul(spec + 7, &end, 0);
		if (end == spec + 7 || *end || v > 0xFF)
			goto bad;
		f->kind = FAULT_WHOAMI;
		f->value = (uint8_t)v;
	} else if (!strncmp(spec, "stuck@", 6)) {
		if (!parse_time(spec + 6, &f->at_s))
			goto bad;
		f->kind = FAULT_STUCK;
	} else if (!strncmp(spec, "reset@", 6)) {
		if (!parse_time(spec + 6, &f->at_s))
			goto bad;
		f->kind = FAULT_RESET;
	} else {
		goto bad;
	}
	faults->n++;
	return 0;
bad:
	snprintf(err, errlen, "bad --fault '%s' (mpu-absent, ak-absent, ak-lost@T, "
		"whoami=0xNN, stuck@T, reset@T)", spec);
	return -1;
}

void fault_took_effect(fault_t *f, double t_s)
{
	f->effective = 1;
	f->effective_s = t_s;
}

void fault_cleared(fault_t *f, double t_s)
{
	f->cleared = 1;
	f->cleared_s = t_s;
}
