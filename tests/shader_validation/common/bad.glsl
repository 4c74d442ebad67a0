// An include with an error on line 3.
void helper() {
  float x = undefined_name;
}
