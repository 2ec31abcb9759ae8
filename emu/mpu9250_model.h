/*
 * mpu9250_model.h -- the MPU-9250's gyro/accel die as an I2C slave.
 *
 * What is modelled (RM-MPU-9250A-00, PS-MPU-9250A-01):
 *  - a 128-byte register file; the first byte written after SLA+W is the
 *    register address, then reads and writes auto-increment (wrapping at
 *    0x7F to 0x00);
 *  - reset values: 0x00 but PWR_MGMT_1 = 0x01 and WHO_AM_I = 0x71;
 *    writes to INT_STATUS, ACCEL/TEMP/GYRO/EXT_SENS_DATA (0x3B..0x60),
 *    I2C_MST_STATUS and WHO_AM_I are ignored;
 *  - PWR_MGMT_1.H_RESET resets every register and clears itself; SLEEP
 *    stops sampling; USER_CTRL bits 2:0 and SIGNAL_PATH_RESET bits 2:0
 *    (reset strobes) read back as 0;
 *  - the output data rate: 1 kHz / (1 + SMPLRT_DIV) when FCHOICE_B = 0 and
 *    DLPF_CFG is 1..6, otherwise 8 kHz (Register 25's note; the 32 kHz
 *    FCHOICE_B rates are taken as 8 kHz too). With `rows` timing one
 *    sample per input row instead;
 *  - samples: gyro 131/65.5/32.8/16.4 LSB/dps by GYRO_FS_SEL, accel
 *    16384/8192/4096/2048 LSB/g by ACCEL_FS_SEL, temperature
 *    (T - 21) * 333.87, rounded half away from zero, saturated to int16,
 *    big-endian. As the register map says for Registers 59..64, the
 *    user-facing copy is updated only while the serial interface is idle:
 *    a sample arriving while the chip is addressed lands at the STOP, so a
 *    burst read never mixes two samples;
 *  - INT_STATUS.RAW_DATA_RDY is set by each sample (whatever INT_ENABLE
 *    says) and cleared by reading INT_STATUS, or any register with
 *    INT_ANYRD_2CLEAR;
 *  - the INT pin, on RAW_RDY_EN: ACTL polarity, LATCH_INT_EN level held
 *    until INT_STATUS is cleared, else a 50 us pulse per sample. It is
 *    driven push-pull (INT_PIN_CFG.OPEN is ignored);
 *  - BYPASS_EN with I2C_MST_EN clear puts the AK8963 on the host bus.
 *
 * Not modelled: FIFO, DMP, the auxiliary I2C master and its slaves, wake-
 * on-motion, self-test, offset registers (they store but do not act),
 * PWR_MGMT_2 axis disables, the low-power accel mode, digital low-pass
 * filtering (samples are the input held at the sample instant) and the
 * start-up and reset times (the chip answers at once).
 */
#ifndef MPU9250_MODEL_H
#define MPU9250_MODEL_H

#include <stdint.h>
#include <sim_avr.h>

#include "emu_timer.h"
#include "i2c_bus.h"
#include "model_log.h"
#include "mpu9250_regs.h"
#include "sensor_feed.h"

typedef struct mpu9250_t {
	avr_t *avr;
	i2c_slave_t slave;
	sensor_feed_t *feed;
	model_log_t *log;

	uint8_t addr;		/* 7-bit I2C address */
	uint8_t whoami;		/* WHO_AM_I value (fault whoami=0xNN) */
	int absent;		/* fault mpu-absent: NACK everything */
	int rows_timing;
	int clock_ppm;		/* sample clock against nominal (--mpu-clock) */

	uint8_t regs[MPU_N_REGS];
	uint8_t ptr;		/* register address counter */
	int expect_reg;		/* next byte written is a register address */
	int addressed;		/* serial interface busy: SLA matched, no STOP yet */
	int pending;		/* a sample waits for the interface to go idle */
	uint8_t pending_data[14];

	/* INT pin */
	avr_irq_t *int_irq;
	char int_port;
	uint8_t int_bit;
	int pulse;		/* a 50 us pulse is on */
	int pin_level;		/* level driven on the AVR pin, -1 unknown */

	emu_timer_t sample_timer;
	emu_timer_t pulse_timer;

	uint64_t samples;
	uint64_t h_resets;
	int trace;
} mpu9250_t;

void mpu9250_init(mpu9250_t *m, uint8_t addr, uint8_t whoami,
		sensor_feed_t *feed, model_log_t *log, int rows_timing);
/* wires INT to AVR pin int_port/int_bit and joins the bus */
int mpu9250_attach(mpu9250_t *m, avr_t *avr, i2c_bus_t *bus,
		char int_port, uint8_t int_bit);
/* all registers back to reset values; `event` goes to the model log */
void mpu9250_reset(mpu9250_t *m, int event);
/* AVR reset: simavr forgot the timers; put them back and re-drive INT */
void mpu9250_avr_reset(mpu9250_t *m);
/* is the AK8963 joined to the host bus (BYPASS_EN, I2C master off) */
int mpu9250_bypass(const mpu9250_t *m);

#endif
