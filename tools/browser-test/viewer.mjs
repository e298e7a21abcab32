// Drive the volskel viewer in headless Chromium: open the preloaded example, move the granularity
// slider, wait for the joint count to change, take a screenshot, download the GLB; or, with
// "walk", play the walk on the preloaded humanoid and sample its elbow over a second.
// usage: node viewer.mjs URL OUT_DIR [walk]   -> prints a JSON summary on stdout
import { chromium } from "playwright-core";
import { statSync } from "node:fs";
import { join } from "node:path";

const [url, out, mode] = process.argv.slice(2);
const browser = await chromium.launch({
  executablePath: process.env.CHROMIUM || "/usr/bin/chromium",
  headless: true,
  args: ["--headless", "--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run",
         "--disable-background-networking", "--disable-component-update", "--disable-sync",
         "--use-angle=swiftshader", "--enable-unsafe-swiftshader"],  // playwright gives each launch a fresh profile
});
const page = await browser.newPage({ viewport: { width: 1200, height: 800 }, acceptDownloads: true });
const errors = [];
page.on("pageerror", (e) => errors.push(String(e)));
page.on("console", (m) => { if (m.type() === "error") errors.push(m.text()); });
page.on("requestfailed", (r) => errors.push(`request failed: ${r.url()}`));
page.on("response", (r) => { if (r.status() >= 400) errors.push(`HTTP ${r.status()}: ${r.url()}`); });
// a failure says what the page saw, not only which wait timed out
process.on("uncaughtException", async (e) => {
  const pageError = await page.textContent("#error").catch(() => "?");
  console.error(JSON.stringify({ failure: String(e), pageError, errors }));
  process.exit(1);
});
await page.goto(url);
const count = async () => Number(await page.textContent("#joint-count"));
await page.waitForFunction(() => /^\d+$/.test(document.querySelector("#joint-count").textContent), null, { timeout: 120000 });
if (mode === "walk") {
  await page.click("#walk");
  await page.waitForFunction(() => document.querySelector("#walk").textContent === "stop walk", null, { timeout: 120000 });
  // the left elbow's angle (degrees) and the hips' height, ten times over a second of the walk
  const samples = [];
  for (let i = 0; i < 10; i++) {
    await page.waitForTimeout(100);
    samples.push(await page.evaluate(() => {
      const s = window.volskel, at = (n) => s.bones[s.joints.names.indexOf(n)].getWorldPosition(new s.THREE.Vector3());
      const a = at("LeftUpperArm"), b = at("LeftLowerArm"), c = at("LeftHand");
      return { elbow: a.sub(b).angleTo(c.sub(b)) * 180 / Math.PI, hips: at("Hips").y };
    }));
  }
  await page.screenshot({ path: join(out, "walk.png") });
  console.log(JSON.stringify({ samples, pageError: await page.textContent("#error"), errors }));
  await browser.close();
  process.exit(0);
}
const counts = [await count()];
for (const value of [0, 100, 70]) {
  const before = await count();
  await page.$eval("#granularity", (el, v) => { el.value = String(v); el.dispatchEvent(new Event("input")); }, value);
  try {
    await page.waitForFunction((b) => Number(document.querySelector("#joint-count").textContent) !== b, before, { timeout: 60000 });
  } catch { /* the count may legitimately stay */ }
  await page.waitForFunction(() => document.querySelector("#status").textContent === "", null, { timeout: 60000 });
  counts.push(await count());
}
await page.screenshot({ path: join(out, "viewer.png") });
const [download] = await Promise.all([page.waitForEvent("download", { timeout: 120000 }), page.click("#download")]);
const glb = join(out, "download.glb");
await download.saveAs(glb);
const error = await page.textContent("#error");
console.log(JSON.stringify({ counts, glb, glbBytes: statSync(glb).size, pageError: error, errors }));
await browser.close();
