// The TWI interrupt's common states (twi_isr.S) and the transfer state it shares with
// twi.cpp: the offsets below are static_asserted there.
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
