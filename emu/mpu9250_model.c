/* mpu9250_model.c -- see mpu9250_model.h */
#include <math.h>
#include <string.h>

#include <avr_ioport.h>

#include "mpu9250_model.h"
#include "trace.h"

/* Registers 27, 28: sensitivity per full-scale setting */
static const double gyro_lsb_per_dps[4] = { 131.0, 65.5, 32.8, 16.4 };
static const double accel_lsb_per_g[4] = { 16384.0, 8192.0, 4096.0, 2048.0 };

static int16_t to_i16(double v)
{
	/* round() is half away from zero */
	double r = round(v);

	if (r > 32767.0)
		return 32767;
	if (r < -32768.0)
		return -32768;
	return (int16_t)r;
}

static int read_only(uint8_t reg)
{
	return reg == MPU_INT_STATUS || reg == MPU_I2C_MST_STATUS ||
		reg == MPU_WHO_AM_I ||
		(reg >= MPU_ACCEL_XOUT_H && reg <= MPU_EXT_SENS_DATA_23);
}

/* ---- INT pin ---------------------------------------------------------- */

static int int_active(const mpu9250_t *m)
{
	if (m->regs[MPU_INT_PIN_CFG] & MPU_LATCH_INT_EN)
		return (m->regs[MPU_INT_STATUS] & m->regs[MPU_INT_ENABLE] & MPU_RAW_RDY) != 0;
	return m->pulse;
}

static void drive_int(mpu9250_t *m)
{
	int active = int_active(m);
	int level = (m->regs[MPU_INT_PIN_CFG] & MPU_ACTL) ? !active : active;
	avr_ioport_external_t ext;

	if (!m->int_irq || level == m->pin_level)
		return;
	m->pin_level = level;
	/*
	 * The pin is an input on the AVR: tell the ioport what the outside
	 * drives, or a later PORTx write (pull-up) would overwrite the level.
	 */
	ext.name = m->int_port;
	ext.mask = 1u << m->int_bit;
	ext.value = (uint8_t)(level << m->int_bit);
	avr_ioctl(m->avr, AVR_IOCTL_IOPORT_SET_EXTERNAL(m->int_port), &ext);
	avr_raise_irq(m->int_irq, level);
}

static avr_cycle_count_t pulse_end(avr_t *avr, avr_cycle_count_t when, void *param)
{
	mpu9250_t *m = param;

	(void)avr;
	(void)when;
	emu_timer_fired(&m->pulse_timer);
	m->pulse = 0;
	drive_int(m);
	return 0;
}

/* ---- sampling --------------------------------------------------------- */

static avr_cycle_count_t sample_period(const mpu9250_t *m)
{
	uint8_t dlpf = m->regs[MPU_CONFIG] & MPU_DLPF_CFG_MASK;
	uint8_t fchoice_b = m->regs[MPU_GYRO_CONFIG] & MPU_FCHOICE_B_MASK;
	/* AVR cycles per cycle of the chip's clock, which runs clock_ppm fast (the
	   datasheet allows +-1% over temperature) */
	double f = m->avr->frequency / (1.0 + m->clock_ppm * 1e-6);

	/* Register 25: SMPLRT_DIV acts only with the 1 kHz DLPF paths */
	if (fchoice_b == 0 && dlpf >= 1 && dlpf <= 6)
		return (avr_cycle_count_t)(f / 1000 * (1 + m->regs[MPU_SMPLRT_DIV]) + 0.5);
	return (avr_cycle_count_t)(f / 8000 + 0.5);
}

static void schedule(mpu9250_t *m, int restart)
{
	double t;

	if (m->rows_timing) {
		/* a replay: the rows set the times, asleep or not */
		if (!emu_timer_armed(&m->sample_timer) && sensor_feed_peek_time(m->feed, &t))
			emu_timer_at(&m->sample_timer, emu_s_to_cycles(m->avr, t));
		return;
	}
	if (m->regs[MPU_PWR_MGMT_1] & MPU_SLEEP) {
		emu_timer_cancel(&m->sample_timer);
		return;
	}
	if (restart || !emu_timer_armed(&m->sample_timer))
		emu_timer_in(&m->sample_timer, sample_period(m));
}

static void put_be(uint8_t *b, int16_t v)
{
	b[0] = (uint8_t)((uint16_t)v >> 8);
	b[1] = (uint8_t)v;
}

static void produce(mpu9250_t *m, const sensor_row_t *r, avr_cycle_count_t at)
{
	double g = gyro_lsb_per_dps[(m->regs[MPU_GYRO_CONFIG] >> MPU_FS_SHIFT) & 3];
	double a = accel_lsb_per_g[(m->regs[MPU_ACCEL_CONFIG] >> MPU_FS_SHIFT) & 3];
	int16_t v[8];
	uint8_t *dst;

	for (int i = 0; i < 3; i++) {
		v[i] = to_i16(r->accel_g[i] * a);
		v[4 + i] = to_i16(r->gyro_dps[i] * g);
	}
	v[3] = to_i16((r->temp_c - MPU_TEMP_OFFSET_C) * MPU_TEMP_SENS_LSB_PER_C);
	v[7] = 0;

	/* user-facing registers follow only while the interface is idle */
	dst = m->addressed ? m->pending_data : &m->regs[MPU_ACCEL_XOUT_H];
	for (int i = 0; i < 7; i++)
		put_be(dst + 2 * i, v[i]);
	m->pending = m->addressed;

	m->regs[MPU_INT_STATUS] |= MPU_RAW_RDY;
	if ((m->regs[MPU_INT_ENABLE] & MPU_RAW_RDY) &&
			!(m->regs[MPU_INT_PIN_CFG] & MPU_LATCH_INT_EN)) {
		m->pulse = 1;
		emu_timer_in(&m->pulse_timer,
			(avr_cycle_count_t)m->avr->frequency / 1000000 * MPU_INT_PULSE_US);
	}
	drive_int(m);

	m->samples++;
	model_log_write(m->log, MODEL_LOG_MPU, 0, r->row, emu_cycles_to_ns(m->avr, at), v);
}

static avr_cycle_count_t sample_tick(avr_t *avr, avr_cycle_count_t when, void *param)
{
	mpu9250_t *m = param;
	avr_cycle_count_t due = emu_timer_fired(&m->sample_timer);
	const sensor_row_t *r;

	(void)when;
	if (m->rows_timing) {
		r = sensor_feed_take(m->feed);
		if (!(m->regs[MPU_PWR_MGMT_1] & MPU_SLEEP))
			produce(m, r, due);
		schedule(m, 0);
		return 0;
	}
	r = sensor_feed_hold(m->feed, (double)due / avr->frequency);
	produce(m, r, due);
	/* next one a period after this one was due: no drift from late firing */
	emu_timer_at(&m->sample_timer, due + sample_period(m));
	return 0;
}

/* ---- registers -------------------------------------------------------- */

void mpu9250_reset(mpu9250_t *m, int event)
{
	memset(m->regs, 0, sizeof(m->regs));
	m->regs[MPU_PWR_MGMT_1] = MPU_PWR_MGMT_1_RESET;
	m->regs[MPU_WHO_AM_I] = m->whoami;
	m->pending = 0;
	m->pulse = 0;
	if (m->avr) {
		emu_timer_cancel(&m->pulse_timer);
		drive_int(m);
		schedule(m, 1);
		if (event) {
			model_log_event(m->log, emu_cycles_to_ns(m->avr, m->avr->cycle), event);
			if (m->trace)
				emu_trace(m->avr, "mpu9250", "reset (%s)",
					event == MODEL_EV_H_RESET ? "H_RESET" : "injected");
		}
	}
}

static void reg_write(mpu9250_t *m, uint8_t reg, uint8_t v)
{
	if (read_only(reg))
		return;
	switch (reg) {
	case MPU_PWR_MGMT_1:
		if (v & MPU_H_RESET) {
			m->h_resets++;
			mpu9250_reset(m, MODEL_EV_H_RESET);
			return;
		}
		m->regs[reg] = v;
		schedule(m, 0);
		break;
	case MPU_SMPLRT_DIV:
	case MPU_CONFIG:
	case MPU_GYRO_CONFIG:
		if (m->regs[reg] == v)
			break;
		m->regs[reg] = v;
		schedule(m, 1);
		break;
	case MPU_INT_PIN_CFG:
	case MPU_INT_ENABLE:
		m->regs[reg] = v;
		drive_int(m);
		break;
	case MPU_USER_CTRL:
		m->regs[reg] = v & ~MPU_USER_CTRL_SELF_CLEAR;
		break;
	case MPU_SIGNAL_PATH_RESET:
		m->regs[reg] = v & ~MPU_SIG_PATH_SELF_CLEAR;
		break;
	default:
		m->regs[reg] = v;
		break;
	}
}

static uint8_t reg_read(mpu9250_t *m, uint8_t reg)
{
	uint8_t v = m->regs[reg];

	if (reg == MPU_INT_STATUS || (m->regs[MPU_INT_PIN_CFG] & MPU_INT_ANYRD_2CLEAR)) {
		m->regs[MPU_INT_STATUS] = 0;
		drive_int(m);
	}
	return v;
}

/* ---- I2C slave -------------------------------------------------------- */

static int mpu_present(void *param)
{
	return !((mpu9250_t *)param)->absent;
}

static int mpu_start(void *param, uint8_t addr7, int read)
{
	mpu9250_t *m = param;

	if (addr7 != m->addr)
		return 0;
	m->addressed = 1;
	m->expect_reg = !read;
	return 1;
}

static int mpu_write(void *param, uint8_t byte)
{
	mpu9250_t *m = param;

	if (m->expect_reg) {
		m->ptr = byte & (MPU_N_REGS - 1);
		m->expect_reg = 0;
		return 1;
	}
	reg_write(m, m->ptr, byte);
	m->ptr = (m->ptr + 1) & (MPU_N_REGS - 1);
	return 1;
}

static uint8_t mpu_read(void *param, int ack)
{
	mpu9250_t *m = param;
	uint8_t v = reg_read(m, m->ptr);

	(void)ack;
	m->ptr = (m->ptr + 1) & (MPU_N_REGS - 1);
	return v;
}

static void mpu_stop(void *param)
{
	mpu9250_t *m = param;

	m->addressed = 0;
	m->expect_reg = 0;
	if (m->pending) {
		memcpy(&m->regs[MPU_ACCEL_XOUT_H], m->pending_data, sizeof(m->pending_data));
		m->pending = 0;
	}
}

/* ---- lifecycle -------------------------------------------------------- */

void mpu9250_init(mpu9250_t *m, uint8_t addr, uint8_t whoami,
		sensor_feed_t *feed, model_log_t *log, int rows_timing)
{
	memset(m, 0, sizeof(*m));
	m->addr = addr;
	m->whoami = whoami;
	m->feed = feed;
	m->log = log;
	m->rows_timing = rows_timing;
	m->pin_level = -1;
	m->slave.name = "mpu9250";
	m->slave.param = m;
	m->slave.present = mpu_present;
	m->slave.start = mpu_start;
	m->slave.write = mpu_write;
	m->slave.read = mpu_read;
	m->slave.stop = mpu_stop;
	mpu9250_reset(m, 0);
}

int mpu9250_attach(mpu9250_t *m, avr_t *avr, i2c_bus_t *bus,
		char int_port, uint8_t int_bit)
{
	m->avr = avr;
	m->int_port = int_port;
	m->int_bit = int_bit;
	m->int_irq = avr_io_getirq(avr, AVR_IOCTL_IOPORT_GETIRQ(int_port), int_bit);
	if (!m->int_irq)
		return -1;
	emu_timer_init(&m->sample_timer, avr, sample_tick, m);
	emu_timer_init(&m->pulse_timer, avr, pulse_end, m);
	i2c_bus_add(bus, &m->slave);
	drive_int(m);
	schedule(m, 1);
	return 0;
}

void mpu9250_avr_reset(mpu9250_t *m)
{
	emu_timer_rearm(&m->sample_timer);
	emu_timer_rearm(&m->pulse_timer);
	m->pin_level = -1;
	drive_int(m);
}

int mpu9250_bypass(const mpu9250_t *m)
{
	return (m->regs[MPU_INT_PIN_CFG] & MPU_BYPASS_EN) &&
		!(m->regs[MPU_USER_CTRL] & MPU_I2C_MST_EN);
}
