/*
 * st_twi.c -- the TWI master model and the MPU-9250 register file.
 * Polled and interrupt-driven transactions, status codes, TWWC, STOP
 * timing, TWEN abort, bit-rate timing, burst access, read-only registers,
 * H_RESET, SLEEP, sample scaling, cycle probes.
 */
#include <avr/interrupt.h>
#include <avr/sleep.h>
#include <util/twi.h>

#include "st.h"

#define TWCR_GO ((1 << TWINT) | (1 << TWEN))

static uint8_t wait_twint(void)
{
	uint16_t n = 0;

	while (!(TWCR & (1 << TWINT)))
		if (++n == 30000)
			return 0;
	return 1;
}

static void status_codes(void)
{
	uint8_t b, s;

	st_check_eq("reset TWSR", TWSR, 0xF8);
	st_check_eq("reset TWAR", TWAR, 0xFE);
	st_check_eq("reset TWDR", TWDR, 0xFF);
	tw_init(12, 0);

	/* TWDR written while TWINT is low: collision, TWDR unchanged */
	TWDR = 0x55;
	st_check("TWWC set", (TWCR & (1 << TWWC)) != 0);
	st_check_eq("TWWC TWDR kept", TWDR, 0xFF);

	st_check_eq("START 0x08", tw_start(), TW_START);
	st_check("TWSTA kept after START", (TWCR & (1 << TWSTA)) != 0);
	TWDR = MPU << 1;
	st_check("TWWC cleared", !(TWCR & (1 << TWWC)));
	TWCR = TWCR_GO;
	st_check("TWINT cleared by writing 1", !(TWCR & (1 << TWINT)));
	wait_twint();
	st_check_eq("SLA+W ACK 0x18", TWSR & 0xF8, TW_MT_SLA_ACK);
	st_check_eq("data ACK 0x28", tw_write(0x75), TW_MT_DATA_ACK);
	st_check_eq("rep START 0x10", tw_start(), TW_REP_START);
	st_check_eq("SLA+R ACK 0x40", tw_write((MPU << 1) | 1), TW_MR_SLA_ACK);
	st_check_eq("read NACK 0x58", tw_read(0, &b), TW_MR_DATA_NACK);
	st_check_eq("WHO_AM_I", b, 0x71);
	TWCR = (1 << TWINT) | (1 << TWSTO) | (1 << TWEN);
	st_check("TWSTO set during STOP", (TWCR & (1 << TWSTO)) != 0);
	while (TWCR & (1 << TWSTO))
		;
	st_check("no TWINT after STOP", !(TWCR & (1 << TWINT)));
	st_check_eq("idle 0xF8 after STOP", TWSR & 0xF8, 0xF8);

	/* nobody at 0x50 */
	st_check_eq("START again 0x08", tw_start(), TW_START);
	st_check_eq("SLA+W NACK 0x20", tw_write(0x50 << 1), TW_MT_SLA_NACK);
	st_check_eq("data NACK 0x30", tw_write(0x00), TW_MT_DATA_NACK);
	st_check_eq("rep START 0x10 (2)", tw_start(), TW_REP_START);
	st_check_eq("SLA+R NACK 0x48", tw_write((0x50 << 1) | 1), TW_MR_SLA_NACK);
	tw_stop();

	/* read with ACK, then NACK */
	tw_start();
	tw_write(MPU << 1);
	tw_write(0x75);
	tw_start();
	tw_write((MPU << 1) | 1);
	s = tw_read(1, &b);
	st_check_eq("read ACK 0x50", s, TW_MR_DATA_ACK);
	st_check_eq("WHO_AM_I via ACK", b, 0x71);
	s = tw_read(0, &b);
	st_check_eq("read 0x76 NACK", s, TW_MR_DATA_NACK);
	tw_stop();

	/* STOP and START together: STOP, then a fresh START (0x08) */
	tw_start();
	tw_write(MPU << 1);
	TWCR = (1 << TWINT) | (1 << TWSTA) | (1 << TWSTO) | (1 << TWEN);
	wait_twint();
	st_check_eq("STO+STA gives 0x08", TWSR & 0xF8, TW_START);
	st_check("STO+STA clears TWSTO", !(TWCR & (1 << TWSTO)));
	tw_stop();

	/* START written while the STOP is still on the wire: queued */
	tw_start();
	tw_write(MPU << 1);
	TWCR = (1 << TWINT) | (1 << TWSTO) | (1 << TWEN);
	TWCR = (1 << TWINT) | (1 << TWSTA) | (1 << TWEN);
	st_check("queued START completes", wait_twint());
	st_check_eq("queued START 0x08", TWSR & 0xF8, TW_START);
	tw_stop();

	/* TWEN=0 in the middle of a byte: nothing completes, bus reusable */
	tw_start();
	TWDR = MPU << 1;
	TWCR = TWCR_GO;
	TWCR = 0;
	{
		uint16_t n;

		for (n = 0; n < 2000 && !(TWCR & (1 << TWINT)); n++)
			;
		st_check("TWEN=0 aborts", !(TWCR & (1 << TWINT)));
	}
	st_check_eq("TWEN=0 idle status", TWSR & 0xF8, 0xF8);
	tw_init(12, 0);
	st_check_eq("after abort WHO_AM_I", reg_read1(MPU, 0x75), 0x71);
}

static uint16_t time_start(void)
{
	uint16_t t;

	TCCR1A = 0;
	TCCR1B = 1 << CS10;
	TCNT1 = 0;
	TWCR = (1 << TWINT) | (1 << TWSTA) | (1 << TWEN);
	while (!(TWCR & (1 << TWINT)))
		;
	t = TCNT1;
	return t;
}

static uint16_t time_byte(uint8_t b)
{
	uint16_t t;

	TWDR = b;
	TCNT1 = 0;
	TWCR = TWCR_GO;
	while (!(TWCR & (1 << TWINT)))
		;
	t = TCNT1;
	return t;
}

/* SCL period = 16 + 2 TWBR 4^TWPS cycles; a byte is 9 periods, START one */
static void bit_rate(void)
{
	uint16_t t;

	tw_init(72, 0);			/* 100 kHz: 160 cycles per bit */
	t = time_start();
	st_check_range("START 100kHz cycles", t, 160, 180);
	t = time_byte(MPU << 1);
	st_check_range("byte 100kHz cycles", t, 1440, 1460);
	tw_stop();

	tw_init(12, 0);			/* 400 kHz: 40 cycles per bit */
	time_start();
	t = time_byte(MPU << 1);
	st_check_range("byte 400kHz cycles", t, 360, 380);
	tw_stop();

	tw_init(18, 1);			/* TWPS=1: 16 + 2*18*4 = 160 */
	time_start();
	t = time_byte(MPU << 1);
	st_check_range("byte TWPS=1 cycles", t, 1440, 1460);
	tw_stop();
	tw_init(12, 0);
}

static void registers(void)
{
	static const uint8_t cfg[4] = { 0x07, 0x03, 0x08, 0x10 };
	uint8_t rb[4], w[2];

	st_check_eq("burst write", reg_write(MPU, 0x19, cfg, 4), 0);
	st_check_eq("burst read", reg_read(MPU, 0x19, rb, 4), 0);
	st_check("burst read back",
		rb[0] == 0x07 && rb[1] == 0x03 && rb[2] == 0x08 && rb[3] == 0x10);
	st_check_eq("PWR_MGMT_1 reset", reg_read1(MPU, 0x6B), 0x01);
	reg_write1(MPU, 0x75, 0x00);
	st_check_eq("WHO_AM_I read-only", reg_read1(MPU, 0x75), 0x71);
	reg_write1(MPU, 0x3A, 0xFF);
	reg_write1(MPU, 0x36, 0xFF);
	st_check_eq("I2C_MST_STATUS read-only", reg_read1(MPU, 0x36), 0x00);
	/* address counter wraps at 0x7F */
	reg_write1(MPU, 0x7F, 0x5A);
	reg_write1(MPU, 0x00, 0xA5);
	st_check_eq("wrap read", reg_read(MPU, 0x7F, w, 2), 0);
	st_check("wrap 0x7F->0x00", w[0] == 0x5A && w[1] == 0xA5);
	/* USER_CTRL reset strobes read back 0 */
	reg_write1(MPU, 0x6A, 0x27);
	st_check_eq("USER_CTRL strobes clear", reg_read1(MPU, 0x6A), 0x20);
	reg_write1(MPU, 0x6A, 0x00);
	/* H_RESET */
	reg_write1(MPU, 0x6B, 0x80);
	st_check_eq("H_RESET clears itself", reg_read1(MPU, 0x6B), 0x01);
	st_check_eq("H_RESET SMPLRT_DIV", reg_read1(MPU, 0x19), 0x00);
	st_check_eq("H_RESET 0x00", reg_read1(MPU, 0x00), 0x00);
}

static void samples(void)
{
	uint8_t d[14];

	/* 100 Hz, +-500 dps, +-8 g */
	reg_write1(MPU, 0x1A, 0x01);
	reg_write1(MPU, 0x19, 9);
	reg_write1(MPU, 0x1B, 1 << 3);
	reg_write1(MPU, 0x1C, 2 << 3);
	st_wait_ms(15);
	st_check_eq("sample read", reg_read(MPU, 0x3B, d, 14), 0);
	st_check_eq("accel x", (d[0] << 8) | d[1], 0);
	st_check_eq("accel y", (d[2] << 8) | d[3], 0);
	st_check_eq("accel z 1g at 8g FS", (d[4] << 8) | d[5], 4096);
	st_check_eq("temp 25C", (d[6] << 8) | d[7], 1335);
	st_check_eq("gyro z", (d[12] << 8) | d[13], 0);

	/* SLEEP stops data-ready */
	reg_write1(MPU, 0x6B, 0x41);
	reg_read1(MPU, 0x3A);
	st_wait_ms(25);
	st_check_eq("asleep: no RAW_DATA_RDY", reg_read1(MPU, 0x3A), 0);
	reg_write1(MPU, 0x6B, 0x01);
	st_wait_ms(15);
	st_check_eq("awake: RAW_DATA_RDY", reg_read1(MPU, 0x3A), 1);
	st_check_eq("INT_STATUS cleared by read", reg_read1(MPU, 0x3A), 0);
}

/* ---- interrupt-driven burst read of ACCEL..GYRO ---- */

static volatile uint8_t isr_buf[14];
static volatile uint8_t isr_n, isr_state, isr_done, isr_err;

ISR(TWI_vect)
{
	uint8_t s = TWSR & 0xF8;

	switch (isr_state) {
	case 0:		/* START sent */
		if (s != TW_START) goto fail;
		TWDR = MPU << 1;
		TWCR = (1 << TWINT) | (1 << TWEN) | (1 << TWIE);
		break;
	case 1:
		if (s != TW_MT_SLA_ACK) goto fail;
		TWDR = 0x3B;
		TWCR = (1 << TWINT) | (1 << TWEN) | (1 << TWIE);
		break;
	case 2:
		if (s != TW_MT_DATA_ACK) goto fail;
		TWCR = (1 << TWINT) | (1 << TWSTA) | (1 << TWEN) | (1 << TWIE);
		break;
	case 3:
		if (s != TW_REP_START) goto fail;
		TWDR = (MPU << 1) | 1;
		TWCR = (1 << TWINT) | (1 << TWEN) | (1 << TWIE);
		break;
	case 4:
		if (s != TW_MR_SLA_ACK) goto fail;
		TWCR = (1 << TWINT) | (1 << TWEN) | (1 << TWIE) | (1 << TWEA);
		break;
	default:
		if (s != TW_MR_DATA_ACK && s != TW_MR_DATA_NACK) goto fail;
		isr_buf[isr_n++] = TWDR;
		if (isr_n == 14) {
			TWCR = (1 << TWINT) | (1 << TWSTO) | (1 << TWEN);
			isr_done = 1;
		} else if (isr_n == 13) {
			TWCR = (1 << TWINT) | (1 << TWEN) | (1 << TWIE);	/* NACK the last */
		} else {
			TWCR = (1 << TWINT) | (1 << TWEN) | (1 << TWIE) | (1 << TWEA);
		}
		break;
	}
	isr_state++;
	return;
fail:
	isr_err = s ? s : 1;
	TWCR = (1 << TWINT) | (1 << TWSTO) | (1 << TWEN);
	isr_done = 1;
}

static void irq_driven(void)
{
	uint8_t d[14];
	uint16_t n = 0;
	uint8_t same = 1;

	/* slow the samples so both reads see the same one */
	reg_write1(MPU, 0x19, 99);	/* 10 Hz */
	st_wait_ms(120);
	isr_state = isr_n = isr_done = isr_err = 0;
	sei();
	TWCR = (1 << TWINT) | (1 << TWSTA) | (1 << TWEN) | (1 << TWIE);
	while (!isr_done && ++n < 60000)
		;
	while (TWCR & (1 << TWSTO))
		;
	st_check("ISR transaction done", isr_done);
	st_check_eq("ISR no error", isr_err, 0);
	reg_read(MPU, 0x3B, d, 14);
	for (uint8_t i = 0; i < 14; i++)
		if (d[i] != isr_buf[i])
			same = 0;
	st_check("ISR data = polled data", same);

	/* TWIE set while TWINT is already high: the interrupt fires at once */
	isr_state = isr_n = isr_done = isr_err = 0;
	TWCR = (1 << TWINT) | (1 << TWSTA) | (1 << TWEN);
	while (!(TWCR & (1 << TWINT)))
		;
	TWCR = (1 << TWEN) | (1 << TWIE) | (1 << TWSTA);	/* TWINT not written */
	n = 0;
	while (!isr_done && ++n < 60000)
		;
	while (TWCR & (1 << TWSTO))
		;
	st_check("TWIE on pending TWINT", isr_done && !isr_err);
	cli();
}

static volatile uint8_t t0_overflows;
ISR(TIMER0_OVF_vect) { t0_overflows++; }

static void probes(void)
{
	PROBE_START(1);
	__builtin_avr_delay_cycles(1000);
	PROBE_END(1);
	for (uint8_t i = 0; i < 3; i++) {
		PROBE_START(2);
		reg_read1(MPU, 0x75);
		PROBE_END(2);
	}
	/* asleep (idle mode) until Timer0 overflows, 256 x 1024 cycles after its count is
	   cleared: the report's "idle" sleep_cycles (from the first probe start on) */
	TCCR0A = 0;
	TCNT0 = 0;
	TIFR0 = 1 << TOV0;
	TIMSK0 = 1 << TOIE0;
	set_sleep_mode(SLEEP_MODE_IDLE);
	sleep_enable();
	TCCR0B = (1 << CS02) | (1 << CS00);	/* clk / 1024 */
	sei();
	sleep_cpu();
	sleep_disable();
	cli();
	TCCR0B = 0;
	TIMSK0 = 0;
	st_check("woken by Timer0", t0_overflows == 1);
}

/* SLEEP with an interrupt already pending, as simavr runs it (docs/emulator.md): after
   "sei; sleep; nop" it is serviced; after "sei; sleep; cli" it is not, where a chip would
   sleep, wake at once and service it. The firmware's main loop keeps an instruction
   between its SLEEP and CLI for this. */
static void sleep_pending(void)
{
	uint8_t n, still;

	set_sleep_mode(SLEEP_MODE_IDLE);
	sleep_enable();
	TCCR0A = 0;
	TCNT0 = 0;
	TIFR0 = 1 << TOV0;
	TIMSK0 = 1 << TOIE0;
	TCCR0B = 1 << CS00;			/* clk / 1: an overflow every 256 cycles */
	while (!(TIFR0 & (1 << TOV0)))		/* pending, with interrupts off */
		;
	t0_overflows = 0;
	__asm__ __volatile__("sei\n\tsleep\n\tnop\n\tcli" ::: "memory");
	st_check("pending interrupt serviced after sei; sleep; nop", t0_overflows == 1);
	while (!(TIFR0 & (1 << TOV0)))
		;
	t0_overflows = 0;
	__asm__ __volatile__("sei\n\tsleep\n\tcli" ::: "memory");
	n = t0_overflows;
	still = (TIFR0 & (1 << TOV0)) != 0;
	TCCR0B = 0;
	TIMSK0 = 0;
	TIFR0 = 1 << TOV0;
	sleep_disable();
	st_check("simavr: not serviced after sei; sleep; cli", n == 0 && still);
}

int main(void)
{
	st_init();
	status_codes();
	bit_rate();
	registers();
	samples();
	irq_driven();
	probes();
	sleep_pending();
	st_done();
}
