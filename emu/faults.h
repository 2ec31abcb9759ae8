/*
 * faults.h -- the --fault specifications and what became of them.
 *
 *   mpu-absent    the MPU-9250 NACKs its address (0x68/0x69), from the start
 *   ak-absent     the AK8963 NACKs 0x0C, from the start
 *   ak-lost@T     the AK8963 NACKs 0x0C from emulated second T on (a broken
 *                 wire to a separate magnetometer board)
 *   whoami=0xNN   the MPU-9250's WHO_AM_I reads 0xNN (also after resets)
 *   stuck@T       from emulated second T a slave holds SDA low: the transfer
 *                 in flight at T, or the next one, never completes until the
 *                 bus is cleared (TWEN=0, nine SCL clocks as GPIO)
 *   reset@T       the sensor package loses power for an instant at T: the
 *                 MPU-9250 and its AK8963 return to their reset state
 *
 * Each record keeps when it took effect and when it was cleared, for the
 * report.
 */
#ifndef FAULTS_H
#define FAULTS_H

#include <stddef.h>
#include <stdint.h>

typedef enum {
	FAULT_MPU_ABSENT = 1,
	FAULT_AK_ABSENT,
	FAULT_WHOAMI,
	FAULT_STUCK,
	FAULT_RESET,
	FAULT_AK_LOST,
} fault_kind_t;

typedef struct fault_t {
	fault_kind_t kind;
	char spec[48];
	double at_s;		/* stuck@T, reset@T, ak-lost@T */
	uint8_t value;		/* whoami= */
	int effective;
	double effective_s;
	int cleared;
	double cleared_s;
} fault_t;

#define FAULTS_MAX 16

typedef struct faults_t {
	fault_t f[FAULTS_MAX];
	int n;
} faults_t;

/* Returns 0, or -1 with a message in err. */
int faults_add(faults_t *faults, const char *spec, char *err, size_t errlen);
void fault_took_effect(fault_t *f, double t_s);
void fault_cleared(fault_t *f, double t_s);

#endif
