// Drives the `marionette view` page in Debian's chromium (headless) and prints what it
// shows as one JSON line. Usage: node view.mjs URL OUT_DIR SCENARIO
//   fox:      pick Run, play, pause, scrub to 0.5 s, frame, screenshot the canvas;
//             then blend and cross-fade checks; prints readouts, markers, fired events.
//   error:    loads the page and reports the error banner.
//   skeleton: a model without meshes (BVH / .mcc): screenshot of the bones.
//   points:   a point cache at 0.5 s: its positions, and a screenshot.
//   sprite:   a sprite sheet's PingPong tag at four times; screenshot of the last frame.
//   compare:  `view SOURCE --compare X.mcc`: plays, pauses, reports the error curve and
//             the per-joint errors.
//   graph:    `view Fox.glb --graph fox_locomotion.toml`: at 1.0 s sets speed to 2, reads
//             the states and pose at 1.15 s and 2 s; then plays, fires `look` while
//             playing, pauses; reports the states, the pose and the recorded inputs.
//   markers:  `view Fox.glb --marker …`: Run's sync and event markers, forward and reversed.
import { chromium } from 'playwright-core';
import { mkdtempSync, rmSync } from 'node:fs';
import { tmpdir } from 'node:os';
import { join } from 'node:path';

const [url, outDir, scenario = 'fox'] = process.argv.slice(2);
const executablePath = process.env.CHROMIUM || '/usr/bin/chromium';
const profile = mkdtempSync(join(tmpdir(), 'marionette-chromium-'));
const context = await chromium.launchPersistentContext(profile, {
  executablePath,
  headless: true,
  timeout: 240000,
  viewport: { width: 1100, height: 760 },
  deviceScaleFactor: 1,
  args: [
    '--headless',
    '--no-sandbox',
    '--disable-gpu',
    '--disable-background-networking',
    '--disable-component-update',
    '--disable-sync',
    '--no-first-run',
    '--use-angle=swiftshader',
    '--enable-unsafe-swiftshader',
  ],
});
const result = { console: [] };
try {
  const page = await context.newPage();
  page.on('console', (m) => result.console.push(`${m.type()}: ${m.text()}`));
  page.on('pageerror', (e) => result.console.push(`pageerror: ${e.message}`));
  await page.goto(`${url}?size=640x480`);
  await page.waitForFunction(() => window.marionetteView && (window.marionetteView.ready || window.marionetteView.lastError), null, { timeout: 30000 });
  const view = () => page.evaluate(() => {
    const s = window.marionetteView;
    return {
      t: s.t,
      cycle: s.cycle,
      playing: s.playing,
      error: s.lastError,
      errorBanner: document.getElementById('error').hidden ? null : document.getElementById('error').textContent,
      readout: document.getElementById('readout').textContent,
      frameNumber: document.getElementById('frame-number').value,
      local: s.pose ? s.pose.local : null,
      progress: s.pose ? s.pose.progress : null,
      fired: s.fired,
      markers: [...document.querySelectorAll('.marker')].map((m) => ({ name: m.dataset.name, global_time: +m.dataset.globalTime })),
      syncMarkers: [...document.querySelectorAll('.sync-marker')].map((m) => ({
        name: m.dataset.name,
        local_time: +m.dataset.localTime,
        global_time: +m.dataset.globalTime,
        left_percent: parseFloat(m.style.left),
      })),
      states: [...document.querySelectorAll('.graph-state')].map((r) => ({
        layer: r.dataset.layer,
        state: r.dataset.state,
        to: r.dataset.to || null,
        progress: r.dataset.progress === '' || r.dataset.progress == null ? null : +r.dataset.progress,
        text: r.textContent,
      })),
      inputsToml: s.inputsToml,
      joints: s.desc && s.desc.joints ? s.desc.joints.map((j) => j.name) : [],
      model: s.pose && s.pose.model ? Array.from(s.pose.model) : [],
    };
  });
  // Waits until the pose for the current time has arrived and two frames were drawn.
  const settle = async () => {
    await page.evaluate(() => window.marionetteView.settled());
    await page.evaluate(() => new Promise((r) => requestAnimationFrame(() => requestAnimationFrame(r))));
  };
  const setTime = async (secs) => {
    await page.fill('#time', String(secs));
    await page.press('#time', 'Enter');
    await settle();
  };
  const frame = async () => {
    const before = await page.evaluate(() => window.marionetteView.framed);
    await page.click('#frame');
    await page.waitForFunction((n) => window.marionetteView.framed > n, before);
    await settle();
  };
  const configured = () => page.waitForFunction(() => window.marionetteView.configured);
  if (scenario === 'error') {
    result.final = await view();
  } else if (scenario === 'graph') {
    await page.uncheck('#grid');
    result.start = await view();
    const setParam = async (name, value) => {
      const before = await page.evaluate(() => window.marionetteView.recorded);
      await page.evaluate(([n, v]) => {
        const input = document.getElementById(`param-${n}`);
        input.value = String(v);
        input.dispatchEvent(new Event('input'));
      }, [name, value]);
      await page.waitForFunction((k) => window.marionetteView.recorded > k, before);
    };
    await setTime(1.0);
    await setParam('speed', 2);
    await setTime(1.15);
    result.transition = await view();
    await setTime(2.0);
    result.moved = await view();
    // Live: play on from 2 s, fire `look` while playing, pause a little later.
    await page.click('#play');
    await page.waitForFunction(() => window.marionetteView.t > 2.4, null, { timeout: 30000 });
    const before = await page.evaluate(() => window.marionetteView.recorded);
    await page.click('#param-look');
    await page.waitForFunction((k) => window.marionetteView.recorded > k, before);
    await page.waitForFunction(() => [...document.querySelectorAll('.graph-state')].some((r) => r.dataset.state === 'Look' || r.dataset.to === 'Look'), null, { timeout: 30000 });
    await page.click('#play');
    await settle();
    result.live = await view();
    await frame();
    await page.screenshot({ path: join(outDir, 'view_graph.png') });
  } else if (scenario === 'markers') {
    await page.selectOption('#clip', { label: 'Run' });
    await configured();
    await settle();
    result.forward = await view();
    await page.click('#reverse');
    await configured();
    await settle();
    result.reversed = await view();
  } else if (scenario === 'compare') {
    await page.click('#play');
    await page.waitForFunction(() => window.marionetteView.t > 0.8, null, { timeout: 30000 });
    await page.click('#play');
    await settle();
    result.final = await view();
    result.compare = await page.evaluate(() => {
      const s = window.marionetteView;
      const c = document.getElementById('error-curve');
      const px = c.getContext('2d').getImageData(0, 0, c.width, c.height).data;
      let lit = 0;
      for (let i = 3; i < px.length; i += 4) if (px[i] > 0) lit++;
      return {
        desc: s.desc.compare,
        errors: s.pose.compareErrors ? Array.from(s.pose.compareErrors) : null,
        compareModel: s.pose.compareModel ? Array.from(s.pose.compareModel) : null,
        curvePixels: lit,
        readout: document.getElementById('compare-readout').textContent,
      };
    });
    await page.screenshot({ path: join(outDir, 'view_compare.png') });
  } else if (scenario === 'sprite') {
    await page.selectOption('#clip', { label: 'PingPong' });
    await configured();
    result.frames = [];
    for (const t of [0.35, 1.2, 2.6, 4.1]) {
      await setTime(t);
      const v = await page.evaluate(() => ({ t: window.marionetteView.pose.t, sprite: window.marionetteView.pose.sprite, readout: document.getElementById('readout').textContent }));
      result.frames.push(v);
    }
    await page.locator('#sprite-canvas').screenshot({ path: join(outDir, 'view_sprite.png') });
    result.final = await view();
  } else if (scenario === 'points') {
    await page.uncheck('#grid');
    await setTime(0.5);
    await frame();
    result.points = await page.evaluate(() => Array.from(window.marionetteView.pose.points));
    await page.locator('#canvas').screenshot({ path: join(outDir, 'view_points.png') });
    result.final = await view();
  } else if (scenario === 'skeleton') {
    await setTime(0.5);
    await frame();
    await page.locator('#canvas').screenshot({ path: join(outDir, 'view_skeleton.png') });
    result.final = await view();
  } else {
    await page.uncheck('#grid');
    await page.selectOption('#clip', { label: 'Run' });
    await configured();
    await settle();
    await page.click('#play');
    await page.waitForFunction(() => window.marionetteView.t > 1.5, null, { timeout: 30000 });
    await page.click('#play');
    await settle();
    result.played = await view();
    await setTime(0.5);
    await frame();
    await page.locator('#canvas').screenshot({ path: join(outDir, 'view_run_0.5.png') });
    result.scrubbed = await view();
    // Blend: Walk into Run at weight 0.3, phase-synced, at 0.5 s.
    await page.selectOption('#clip', { label: 'Walk' });
    await page.selectOption('#blend-clip', { label: 'Run' });
    await page.check('#blend-sync');
    await page.evaluate(() => {
      const w = document.getElementById('blend-weight');
      w.value = '0.3';
      w.dispatchEvent(new Event('input'));
    });
    await page.check('#blend-on');
    await configured();
    await setTime(0.25);
    await setTime(0.5);
    result.blend = await view();
    // Cross-fade: Walk to Run at 0.4 s over 0.3 s, at 0.5 s (no blend).
    await page.uncheck('#blend-on');
    await page.uncheck('#blend-sync');
    await page.fill('#fade-at', '0.4');
    await page.press('#fade-at', 'Enter');
    await page.fill('#fade-secs', '0.3');
    await page.press('#fade-secs', 'Enter');
    await page.check('#fade-on');
    await configured();
    await setTime(0.45);
    await setTime(0.5);
    result.fade = await view();
    await page.check('#skeleton');
    await page.uncheck('#fade-on');
    await configured();
    await setTime(0.5);
    await page.screenshot({ path: join(outDir, 'view_page.png') });
  }
} catch (e) {
  result.failure = String(e && e.stack || e);
} finally {
  await context.close();
  rmSync(profile, { recursive: true, force: true });
}
console.log(JSON.stringify(result));
