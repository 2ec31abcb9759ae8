#!/bin/sh
# run.sh EMU DIR BOOT -- runs the self-test programs in the emulator and
# checks what they print on the UART, the JSON report and the model log.
# BOOT holds the bootloaders (make -C emu bootloaders). Ends with
# "N passed, M failed"; exits 1 if anything failed.
EMU=$1
DIR=$2
BOOT=$3
HERE=$(cd "$(dirname "$0")" && pwd)
cd "$DIR" || exit 2
pass=0
fail=0

ok() { pass=$((pass + 1)); echo "ok   $1"; }
bad() { fail=$((fail + 1)); echo "FAIL $1"; [ -n "$2" ] && sed 's/^/     /' "$2" | grep -v '^     PASS' | head -20; }

# run NAME MCU ELF SECONDS [emulator options...]: NAME.out, NAME.json, NAME.log, NAME.err
# (ELF "": none, for a run with only a bootloader)
run() {
	name=$1 mcu=$2 elf=$3 secs=$4
	shift 4
	"$EMU" --mcu "$mcu" ${elf:+--elf "$elf"} --seconds "$secs" --uart-out "$name.out" \
		--model-log "$name.log" "$@" > "$name.json" 2> "$name.err"
	echo $? > "$name.rc"
}

# uart_ok NAME: every check passed and the program halted
uart_ok() {
	if grep -q '^DONE fails=0$' "$1.out" && ! grep -q '^FAIL' "$1.out" &&
			[ "$(cat "$1.rc")" = 0 ] && grep -q '"halted": true' "$1.json"; then
		ok "$1 ($(grep -c '^PASS' "$1.out") checks)"
	else
		bad "$1" "$1.out"
		cat "$1.err"
	fi
}

# check NAME WHAT PYTHON-EXPR: the expression holds (check.py: j is the
# report, log the model log's records, uart the UART lines)
check() {
	name=$1 what=$2 expr=$3
	if python3 "$HERE/check.py" "$name" "$expr"; then ok "$name: $what"; else bad "$name: $what"; fi
}

for b in uno mega; do
	mcu=atmega328p
	[ $b = mega ] && mcu=atmega2560
	run twi-$b $mcu st_twi-$b.elf 2 --profile twi-$b.prof
	uart_ok twi-$b
	check twi-$b "probe of 1000 delay cycles" \
		'j["probes"]["1"]["median"] == 1002 and j["probes"]["2"]["count"] == 3'
	check twi-$b "idle: one sleep of 256 x 1024 cycles counted from the first probe" \
		'262144 - 1024 <= j["idle"]["sleep_cycles"] <= 262144 + 1024 and j["idle"]["cycles"] > j["idle"]["sleep_cycles"]'
	check twi-$b "--profile holds the cycles awake from the first probe on" \
		'abs(profile_total("twi-'$b'") - (j["idle"]["cycles"] - j["idle"]["sleep_cycles"])) <= 4'
	run int-$b $mcu st_int-$b.elf 5
	uart_ok int-$b
	run mag-$b $mcu st_mag-$b.elf 5
	uart_ok mag-$b
	check mag-$b "ak_regs report the fuse ROM" 'j["ak_regs"][16:19] == [0xB0, 0xB4, 0xA6]'
	run fault-$b $mcu st_fault-$b.elf 2 --fault stuck@0.05 --fault reset@0.3
	uart_ok fault-$b
	check fault-$b "fault times in the report" \
		'abs(j["faults"][0]["effective_s"] - 0.05) < 0.002 and j["faults"][0]["cleared_s"] > 0.05 and j["faults"][1]["effective_s"] == 0.3'
	check fault-$b "stuck, released, reset events logged" \
		'[r.v[0] for r in log if r.kind == 3] == [3, 4, 2]'
done

for spec in ":ID 68=1 69=0 WHOAMI=71 AK=1" "--fault mpu-absent:ID 68=0 69=0 WHOAMI=EE AK=0" \
		"--fault whoami=0x73:ID 68=1 69=0 WHOAMI=73 AK=1" \
		"--fault ak-absent:ID 68=1 69=0 WHOAMI=71 AK=0" "--ad0 1:ID 68=0 69=1 WHOAMI=71 AK=1"; do
	args=${spec%%:*}
	want=${spec#*:}
	# shellcheck disable=SC2086
	"$EMU" --mcu atmega328p --elf st_ident-uno.elf --seconds 1 --uart-out ident.out $args > ident.json
	if [ "$(head -1 ident.out)" = "$want" ]; then ok "ident [$args]"; else bad "ident [$args]: $(head -1 ident.out)"; fi
done

run asa-uno atmega328p st_ident-uno.elf 1 --asa 1,0x02,255
check asa-uno "--asa sets the fuse ROM" 'j["ak_regs"][16:19] == [1, 2, 255]'
check twi-uno "default scene: samples from no input row" \
	'all(r.row == 0xFFFFFFFF for r in log if r.kind == 1) and j["mpu_samples"] == len([r for r in log if r.kind == 1])'

head -c 300 /dev/urandom | tr -d '\000' | head -c 100 > rx.bin
printf '\000' >> rx.bin
want="RX n=100 sum=$(od -An -v -tu1 rx.bin | tr -s ' ' '\n' | awk '{s += $1} END {print s}')"
run uart-uno atmega328p st_uart-uno.elf 1 --uart-in rx.bin
uart_ok uart-uno
if grep -qx "$want" uart-uno.out; then ok "uart-in bytes arrive intact"; else bad "uart-in: want $want" uart-uno.out; fi
check uart-uno "uart counters" 'j["uart_rx_bytes"] == 101 and j["uart_bytes"] > 0'

./mkinput in.fx 200 0.005 0.001 0.5
run rows-uno atmega328p st_input-uno.elf 1.2 --input in.fx --timing rows
check rows-uno "one sample per row, at its time, values from the row" 'rows_ok(j, log, uart)'
run odr-uno atmega328p st_input-uno.elf 1.2 --input in.fx
check odr-uno "zero-order hold at 100 Hz" 'odr_ok(j, log, uart)'
check odr-uno "HOFL from the big field on" 'hofl_ok(log)'
# the datasheet's limit itself: |X|+|Y|+|Z| = 4912 uT overflows
./mkinput edge.fx 200 0.005 0.001 0.5 4912
run hofl-uno atmega328p st_input-uno.elf 1.2 --input edge.fx
check hofl-uno "HOFL at exactly 4912 uT" 'hofl_ok(log)'

run crash-uno atmega328p st_crash-uno.elf 1
if [ "$(cat crash-uno.rc)" = 3 ] && grep -q '"crashed": true' crash-uno.json; then ok "crash: exit 3, crashed"; else bad "crash" crash-uno.err; fi

run wdt-uno atmega328p st_wdt-uno.elf 2
uart_ok wdt-uno
check wdt-uno "one AVR reset" 'j["avr_resets"] == 1'

run rt-uno atmega328p st_bench_idle-uno.elf 0.3 --realtime
check rt-uno "--realtime paces to the wall clock" '0.29 < j["wall_s"] < 0.5'

# EEPROM: kept through a watchdog reset, and in the --eeprom file from one run to the next
for b in uno mega; do
	mcu=atmega328p size=1024
	[ $b = mega ] && mcu=atmega2560 size=4096
	rm -f ee-$b.bin
	for n in 1 2; do
		run eeprom$n-$b $mcu st_eeprom-$b.elf 1 --eeprom ee-$b.bin
		uart_ok eeprom$n-$b
		if grep -qx "EE runs=$n" eeprom$n-$b.out && [ "$(wc -c < ee-$b.bin)" = $size ]; then
			ok "eeprom $b: run $n found run $((n - 1))'s record, $size-byte file"
		else bad "eeprom $b: run $n" eeprom$n-$b.out; fi
	done
done

# bootloaders: the reset vector is theirs, they start the application at power-on and
# after its watchdog resets. Optiboot goes straight to it; stk500v2 waits its second at
# power-on, and after a watchdog reset too: its WDRF shortcut EICALLs 0 with EIND = 1
# (avr-libc's start-up code points EIND at its own vectors), lands in blank flash at
# 0x20000, slides back into itself and, MCUSR cleared by then, waits (docs/emulator.md)
run boot-uno atmega328p st_boot-uno.elf 1 --bootloader "$BOOT/optiboot_atmega328.hex"
uart_ok boot-uno
check boot-uno "two watchdog resets, no wait" 'j["avr_resets"] == 2 and j["emulated_s"] < 0.1'
run boot-mega atmega2560 st_boot-mega.elf 3 --bootloader "$BOOT/stk500v2_atmega2560.hex"
uart_ok boot-mega
check boot-mega "two watchdog resets" 'j["avr_resets"] == 2'
run blank-uno atmega328p "" 0.5 --bootloader "$BOOT/optiboot_atmega328.hex"
check blank-uno "a blank application: Optiboot and the 0xFF flash take turns, no crash" \
	'j["ended_by"] == "seconds" and not j["crashed"] and j["uart_bytes"] == 0'
if "$EMU" --mcu atmega328p --bootloader "$BOOT/optiboot_atmega328.elf" --seconds 1 > /dev/null 2>&1; [ $? = 2 ]; then
	ok "bootloader: not HEX: exit 2"; else bad "bootloader: not HEX: exit 2"; fi
if [ -f /usr/share/arduino/hardware/arduino/avr/bootloaders/optiboot/optiboot_atmega328.hex ]; then
	if "$EMU" --mcu atmega328p --bootloader \
			/usr/share/arduino/hardware/arduino/avr/bootloaders/optiboot/optiboot_atmega328.hex \
			--seconds 1 > /dev/null 2> boot532.err; [ $? = 2 ] && grep -q "past the end" boot532.err; then
		ok "bootloader: Debian's 532-byte Optiboot overruns the flash: exit 2"
	else bad "bootloader: 532-byte Optiboot" boot532.err; fi
fi

# the pty: opening it resets the AVR (DTR); bytes both ways at the line's rate; a host
# that stops reading holds the emulation instead of losing bytes; SIGTERM ends the run
# start NAME ARGS...: the emulator in the background on NAME.pty, until stop NAME
start() {
	name=$1
	shift
	rm -f "$name.pty"
	"$EMU" --pty-link "$name.pty" --seconds 0 --uart-out "$name.out" "$@" \
		> "$name.json" 2> "$name.err" &
	pid=$!
	i=0
	while [ ! -L "$name.pty" ] && [ $i -lt 100 ]; do sleep 0.02; i=$((i + 1)); done
}
stop() {
	kill -TERM $pid 2> /dev/null
	wait $pid
	echo $? > "$1.rc"
}
host() {
	if python3 "$HERE/pty_host.py" "$@" > "$1.host" 2>&1; then ok "pty $1: $(grep -c '^PASS' "$1.host") checks"
	else bad "pty $1" "$1.host"; fi
}
start echo --mcu atmega328p --elf st_echo-uno.elf --realtime
host echo echo.pty
stop echo
check echo "two DTR resets, ended by SIGTERM, exit 0, link removed" \
	'j["dtr_resets"] == 2 and j["pty"]["opens"] == 2 and j["ended_by"] == "signal" and open("echo.rc").read().strip() == "0" and not __import__("os").path.lexists("echo.pty")'
start stream --mcu atmega328p --elf st_stream-uno.elf
host stream stream.pty
stop stream
check stream "the emulation waited for the host" 'j["pty"]["holds"] > 0 and j["pty"]["hold_s"] > 0.2'
"$EMU" --mcu atmega328p --elf st_echo-uno.elf --pty --seconds 0 --pty-idle 0.2 > idle.json 2> idle.err
check idle "--pty-idle: nobody opened it, the run ended" '0.15 < j["wall_s"] < 1 and j["ended_by"] == "pty-idle"'

# avrdude writes a program through each bootloader on a pty, as the Arduino IDE does
flash() {
	name=$1 part=$2 prog=$3 hex=$4
	shift 4
	start "$name" "$@" --realtime
	if avrdude -p "$part" -c "$prog" -P "$name.pty" -b 115200 -D -U "flash:w:$hex:i" \
			> "$name.avrdude" 2>&1 && grep -q "bytes of flash verified" "$name.avrdude"; then
		i=0
		while ! grep -q "^BOOT" "$name.out" && [ $i -lt 100 ]; do sleep 0.02; i=$((i + 1)); done
		if grep -q "^BOOT" "$name.out"; then ok "$name: avrdude -c $prog wrote and verified it, it runs"
		else bad "$name: the program did not start" "$name.out"; fi
	else
		bad "$name: avrdude -c $prog" "$name.avrdude"
	fi
	stop "$name"
}
if command -v avrdude > /dev/null; then
	flash flash-uno atmega328p arduino st_echo-uno.hex --mcu atmega328p \
		--bootloader "$BOOT/optiboot_atmega328.hex"
	flash flash-mega atmega2560 wiring st_echo-mega.hex --mcu atmega2560 \
		--bootloader "$BOOT/stk500v2_atmega2560.hex"
else
	echo "skip avrdude through the bootloaders: no avrdude"
fi

if "$EMU" --mcu atmega328p --elf nothing.elf --seconds 1 > /dev/null 2>&1; [ $? = 2 ]; then
	ok "missing ELF: exit 2"; else bad "missing ELF: exit 2"; fi
printf 'FXIN0002' > bad.fx
if "$EMU" --mcu atmega328p --elf st_ident-uno.elf --seconds 1 --input bad.fx > /dev/null 2>&1; [ $? = 2 ]; then
	ok "bad input header: exit 2"; else bad "bad input header: exit 2"; fi
if "$EMU" --mcu atmega328p --seconds 1 --fault bogus > /dev/null 2>&1; [ $? = 2 ]; then
	ok "bad options: exit 2"; else bad "bad options: exit 2"; fi

echo "selftest: $pass passed, $fail failed"
[ "$fail" = 0 ]
