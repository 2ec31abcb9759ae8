// The TWI interrupt's common states (twi_isr.S) and the transfer state it shares with
// twi.cpp: the offsets below are static_asserted there.
#pragma once

#define TWI_X_SLA 0    // uint8_t sla (7-bit address << 1 | R/W)
#define TWI_X_TX 1     // const uint8_t* tx
#define TWI_X_NTX 3    // uint8_t ntx
#define TWI_X_RX 4     // uint8_t* rx, the next received byte's place
#define TWI_X_NRX 6    // uint8_t nrx, the bytes still to receive
#define TWI_X_INDEX 7  // uint8_t index, the bytes sent
