// app.h - the sketch's setup() and loop(), kept out of the .ino so it stays a
// two-line Arduino sketch that the IDE and the Makefile build alike.

#ifndef HAPTICD_APP_H
#define HAPTICD_APP_H

namespace app {

void setup();
void loop();

}  // namespace app

#endif  // HAPTICD_APP_H
