// The TWI interrupt's fast path (twi_isr.S) and the transfer state it shares with
// twi.cpp: the offsets below are static_asserted there.
#pragma once

#define TWI_X_RX 4     // uint8_t* rx
#define TWI_X_NRX 6    // uint8_t nrx
#define TWI_X_INDEX 7  // uint8_t index
