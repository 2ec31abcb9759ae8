// The state the TWI interrupt (twi_isr.S) and the data-ready interrupt (drdy_isr.S) share
// with twi.cpp: the offsets below are static_asserted there.
#pragma once

#define TWI_X_SLA 0    // uint8_t sla (7-bit address << 1 | R/W)
#define TWI_X_TX 1     // const uint8_t* tx
#define TWI_X_NTX 3    // uint8_t ntx
#define TWI_X_LAST 4   // uint8_t last, the low byte of the last received byte's address
#define TWI_X_NRX 5    // uint8_t nrx, the bytes to receive
#define TWI_X_INDEX 6  // uint8_t index, the bytes sent
// The next received byte's address: GPIOR1 (low byte), GPIOR2 (high). I/O registers, read
// and written in one cycle each, where the same pointer in RAM took two. (GPIOR0 is the
// emulator's probe register, hal/avr/clock.h.)
#define TWI_X_DONE 7    // volatile bool done
#define TWI_X_RESULT 8  // volatile fx::BusResult result
#define BUS_ERROR 4     // fx::BusResult::kError

// The prefetch's state (twi.cpp's Prefetcher, fx_twi_pf), which the data-ready interrupt
// (drdy_isr.S) kicks: the fields it uses.
#define PF_ARMED 0       // volatile bool
#define PF_SLA7 1        // uint8_t, the first burst's address
#define PF_REG 2         // uint8_t, its register (the transfer's one byte to send)
#define PF_N 3           // uint8_t, its bytes
#define PF_CHAIN 7       // volatile bool: the next read carries the second burst
#define PF_BUDGET_1 8    // uint16_t ticks: the first burst alone
#define PF_BUDGET_2 10   // uint16_t ticks: both
#define PF_RUN 12        // volatile uint8_t: the slot on the wire, 0xFF none
#define PF_IN_SECOND 13  // volatile bool
#define PF_T0 14         // volatile uint16_t: ticks at its START
#define PF_BUDGET 16     // uint16_t
#define PF_KICK 18       // uint8_t: the slot the next data-ready uses
#define PF_SLOT 20       // Slot slot[2]
#define PF_SLOT_SIZE 32
#define S_STATE 0        // volatile uint8_t: kFree 0, kPending, kRunning, kEnded
#define S_RESULT 1       // volatile fx::BusResult
#define S_RESULT_2 2     // volatile fx::BusResult
#define S_SECOND 3       // bool
#define S_DRDY_COUNT 4   // uint16_t
#define S_DRDY_T 6       // uint32_t
#define S_BYTES 10       // uint8_t[14]
#define S_PENDING 1
#define S_RUNNING 2
#define S_ENDED 3
