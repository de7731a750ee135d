// bare_main.cpp - main() for the build without the Arduino core (the Makefile).
// The Arduino IDE brings its own main(), which calls setup() and loop() the
// same way, so this file compiles to nothing there.

#if !defined(ARDUINO)

void setup();
void loop();

int main() {
  setup();
  for (;;) {
    loop();
  }
}

#endif
